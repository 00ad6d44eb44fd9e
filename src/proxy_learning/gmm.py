"""Gaussian mixture models: evaluation (numpy and CasADi) and fitting by EM.

A mixture is p(x) = Σ_k w_k N(x | μ_k, Σ_k). Every evaluation goes through
the Cholesky factor of each precision (P_k = L_k^{-1} with Σ_k = L_k L_kᵀ),
computed once, and a log-sum-exp shifted by the largest term, so log p stays
finite and accurate far from every component (where p itself underflows).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from threadpoolctl import threadpool_limits


def logsumexp_rows(a: np.ndarray) -> np.ndarray:
    """log Σ_k exp(a[..., k]), shifted by the row maximum (never overflows)."""
    shift = np.max(a, axis=-1, keepdims=True)
    return np.log(np.sum(np.exp(a - shift), axis=-1)) + shift[..., 0]


class InvalidMixtureError(ValueError):
    """Mixture parameters that do not define a density.

    Attributes:
        component: Index of the offending component, or None if the whole
            parameter set is wrong (shapes, weights).
        reason: What is wrong.
    """

    def __init__(self, reason: str, component: int | None = None) -> None:
        super().__init__(reason if component is None else f"component {component}: {reason}")
        self.component = component
        self.reason = reason


@dataclass(frozen=True)
class GaussianMixture:
    """A Gaussian mixture with precomputed precision Cholesky factors.

    Attributes:
        weights: Mixture weights, shape (K,), positive and summing to 1.
        means: Component means [m], shape (K, D).
        covariances: Component covariances [m^2], shape (K, D, D), symmetric
            positive definite.
    """

    weights: np.ndarray
    means: np.ndarray
    covariances: np.ndarray
    _precision_cholesky: np.ndarray = field(init=False, repr=False, compare=False)
    _log_normalisers: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        weights = np.asarray(self.weights, dtype=float).reshape(-1)
        means = np.atleast_2d(np.asarray(self.means, dtype=float))
        covariances = np.asarray(self.covariances, dtype=float)
        n_components, dim = means.shape
        if weights.shape != (n_components,) or covariances.shape != (n_components, dim, dim):
            raise InvalidMixtureError(f"shapes weights {weights.shape}, means {means.shape}, "
                                      f"covariances {covariances.shape} do not agree")
        if np.any(weights <= 0) or abs(weights.sum() - 1.0) > 1e-9:
            raise InvalidMixtureError(f"weights must be positive and sum to 1 (sum {weights.sum():.12g})")
        if not np.allclose(covariances, np.swapaxes(covariances, 1, 2), atol=1e-12, rtol=1e-9):
            bad = np.flatnonzero(np.any(np.abs(covariances - np.swapaxes(covariances, 1, 2)) > 1e-9, axis=(1, 2)))
            raise InvalidMixtureError("covariance is not symmetric", int(bad[0]) if bad.size else None)
        eigenvalues = np.linalg.eigvalsh(covariances)
        if np.any(eigenvalues[:, 0] <= 0):
            raise InvalidMixtureError("covariance is not positive definite",
                                      int(np.flatnonzero(eigenvalues[:, 0] <= 0)[0]))
        cholesky = np.linalg.cholesky(covariances)
        # inverse of a lower-triangular factor is lower triangular; tril drops rounding noise
        precision_cholesky = np.tril(np.linalg.inv(cholesky))
        # log(w_k) - D/2 log(2π) - 1/2 log det Σ_k
        log_normalisers = (np.log(weights) - 0.5 * dim * math.log(2.0 * math.pi)
                           - np.sum(np.log(np.diagonal(cholesky, axis1=1, axis2=2)), axis=1))
        for name, value in (("weights", weights), ("means", means), ("covariances", covariances),
                            ("_precision_cholesky", precision_cholesky),
                            ("_log_normalisers", log_normalisers)):
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    @property
    def n_components(self) -> int:
        """Number of components K."""
        return self.means.shape[0]

    @property
    def dim(self) -> int:
        """Dimension D of the space."""
        return self.means.shape[1]

    def component_log_densities(self, x: np.ndarray) -> np.ndarray:
        """log(w_k N(x | μ_k, Σ_k)) for every component, shape (..., K)."""
        x = np.asarray(x, dtype=float)
        flat = x.reshape(-1, self.dim)
        out = np.empty((flat.shape[0], self.n_components))
        for k in range(self.n_components):
            z = (flat - self.means[k]) @ self._precision_cholesky[k].T
            out[:, k] = self._log_normalisers[k] - 0.5 * np.einsum("ij,ij->i", z, z)
        return out.reshape(x.shape[:-1] + (self.n_components,))

    def logpdf(self, x: np.ndarray) -> np.ndarray:
        """log p(x), numerically stable.

        Args:
            x: Points [m], shape (..., D).

        Returns:
            log density [log(1/m^D)], shape (...).
        """
        return logsumexp_rows(self.component_log_densities(x))

    def casadi_logpdf(self, x):
        """log p(x) as a CasADi expression (same maths as :meth:`logpdf`).

        The log-sum-exp is shifted by the largest component term; the shift
        cancels in value and gradient, so the expression is smooth wherever
        the components are.

        Args:
            x: Point [m], casadi ``SX``/``MX`` (or ``DM``) of shape (D, 1).

        Returns:
            Scalar casadi expression of the same type.
        """
        import casadi as ca

        terms = []
        for k in range(self.n_components):
            precision_cholesky = ca.sparsify(ca.DM(self._precision_cholesky[k]))
            z = ca.mtimes(precision_cholesky, x - ca.DM(self.means[k]))
            terms.append(float(self._log_normalisers[k]) - 0.5 * ca.dot(z, z))
        stacked = ca.vertcat(*terms)
        if self.n_components == 1:
            return stacked
        shift = ca.mmax(stacked)
        return shift + ca.log(ca.sum1(ca.exp(stacked - shift)))

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """Draw n points, shape (n, D)."""
        labels = rng.choice(self.n_components, size=n, p=self.weights)
        out = np.empty((n, self.dim))
        for k in range(self.n_components):
            idx = np.flatnonzero(labels == k)
            cholesky = np.linalg.cholesky(self.covariances[k])
            out[idx] = self.means[k] + rng.standard_normal((idx.size, self.dim)) @ cholesky.T
        return out

    def mean(self) -> np.ndarray:
        """Mean of the mixture, Σ_k w_k μ_k [m], shape (D,)."""
        return self.weights @ self.means

    def mode(self, iterations: int = 500, tolerance: float = 1e-10) -> np.ndarray:
        """Highest-density point [m], shape (D,).

        The fixed-point (mean-shift) iteration x ← (Σ_k r_k P_k)⁻¹ Σ_k r_k P_k μ_k,
        with r_k the responsibilities at x and P_k the precisions, climbs to a
        local maximum (Carreira-Perpiñán 2000); started from every component
        mean, the best of those maxima is the mode.
        """
        precisions = np.einsum("kji,kjl->kil", self._precision_cholesky, self._precision_cholesky)
        weighted_means = np.einsum("kij,kj->ki", precisions, self.means)
        best, best_log = self.means[0], -np.inf
        for start in self.means:
            x = start.copy()
            for _ in range(iterations):
                log_r = self.component_log_densities(x)
                r = np.exp(log_r - log_r.max())
                step = np.linalg.solve(np.tensordot(r, precisions, axes=1), r @ weighted_means)
                converged = np.linalg.norm(step - x) < tolerance
                x = step
                if converged:
                    break
            value = float(self.logpdf(x))
            if value > best_log:
                best, best_log = x, value
        return best

    def marginal(self, axes: tuple[int, ...]) -> GaussianMixture:
        """Marginal density over the coordinates ``axes`` (exact for a GMM)."""
        axes = list(axes)
        return GaussianMixture(self.weights, self.means[:, axes],
                               self.covariances[:, axes][:, :, axes])

    def to_dict(self) -> dict:
        """Plain lists, for YAML."""
        return {"weights": self.weights.tolist(), "means": self.means.tolist(),
                "covariances": self.covariances.tolist()}

    @classmethod
    def from_dict(cls, data: dict) -> GaussianMixture:
        """Inverse of :meth:`to_dict`."""
        return cls(np.array(data["weights"], float), np.array(data["means"], float),
                   np.array(data["covariances"], float))


@dataclass(frozen=True)
class EmSettings:
    """Settings of :func:`fit_gmm`.

    Attributes:
        max_iterations: EM iterations per restart.
        tolerance: Stop when the mean log-likelihood [nats per sample]
            improves by less than this.
        covariance_floor: Added to every covariance diagonal [m^2]; keeps a
            component from collapsing onto a few samples.
        restarts: Independent k-means++ initialisations; the best
            log-likelihood wins.
        kmeans_iterations: Lloyd iterations of the initialisation.
    """

    max_iterations: int = 200
    tolerance: float = 1e-4
    covariance_floor: float = 1e-6
    restarts: int = 1
    kmeans_iterations: int = 10


@dataclass(frozen=True)
class EmResult:
    """Outcome of :func:`fit_gmm`.

    Attributes:
        mixture: The fitted mixture.
        mean_log_likelihood: Mean log p over the data [nats per sample].
        iterations: EM iterations of the winning restart.
        converged: Whether the winning restart met the tolerance.
    """

    mixture: GaussianMixture
    mean_log_likelihood: float
    iterations: int
    converged: bool


def _kmeans_labels(data: np.ndarray, n_components: int, iterations: int,
                   rng: np.random.Generator) -> np.ndarray:
    """k-means++ seeding followed by Lloyd iterations; returns labels (N,)."""
    n = data.shape[0]
    centres = [data[rng.integers(n)]]
    closest = np.sum((data - centres[0]) ** 2, axis=1)
    for _ in range(1, n_components):
        total = closest.sum()
        index = rng.choice(n, p=closest / total) if total > 0 else rng.integers(n)
        centres.append(data[index])
        closest = np.minimum(closest, np.sum((data - data[index]) ** 2, axis=1))
    centres = np.array(centres)
    labels = np.zeros(n, dtype=int)
    for _ in range(iterations):
        distances = (np.sum(data ** 2, axis=1)[:, None] - 2.0 * data @ centres.T
                     + np.sum(centres ** 2, axis=1)[None, :])
        labels = np.argmin(distances, axis=1)
        for k in range(n_components):
            members = data[labels == k]
            if len(members):
                centres[k] = members.mean(axis=0)
    return labels


class _QuadraticFeatures:
    """Per-sample products x_i x_j (i ≤ j), so that every quadratic form and
    second moment of EM is one matrix product over all components.

    EM works on data centred on its mean, which keeps the second-moment
    formula Σ = E[x xᵀ] − μ μᵀ free of cancellation.
    """

    def __init__(self, data: np.ndarray) -> None:
        self.data = data
        self.rows, self.cols = np.triu_indices(data.shape[1])
        self.products = data[:, self.rows] * data[:, self.cols]  # (N, P)

    def log_components(self, weights: np.ndarray, means: np.ndarray, covariances: np.ndarray) -> np.ndarray:
        """log(w_k N(x_n | μ_k, Σ_k)), shape (N, K)."""
        precisions = np.linalg.inv(covariances)
        off_diagonal = np.where(self.rows == self.cols, 1.0, 2.0)
        quadratic = precisions[:, self.rows, self.cols] * off_diagonal  # (K, P)
        linear = np.einsum("kij,kj->ki", precisions, means)  # Λ μ, (K, D)
        constant = np.einsum("ki,ki->k", linear, means)  # μᵀ Λ μ
        mahalanobis = self.products @ quadratic.T - 2.0 * self.data @ linear.T + constant[None, :]
        _, log_det = np.linalg.slogdet(covariances)
        normaliser = np.log(weights) - 0.5 * (self.data.shape[1] * math.log(2.0 * math.pi) + log_det)
        return normaliser[None, :] - 0.5 * np.maximum(mahalanobis, 0.0)

    def m_step(self, responsibilities: np.ndarray,
               covariance_floor: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Weights, means and covariances maximising the expected log-likelihood."""
        counts = responsibilities.sum(axis=0) + 10.0 * np.finfo(float).eps
        means = (responsibilities.T @ self.data) / counts[:, None]
        second = (responsibilities.T @ self.products) / counts[:, None]  # (K, P)
        dim = self.data.shape[1]
        covariances = np.zeros((len(counts), dim, dim))
        covariances[:, self.rows, self.cols] = second
        covariances[:, self.cols, self.rows] = second
        covariances -= np.einsum("ki,kj->kij", means, means)
        covariances += covariance_floor * np.eye(dim)
        return counts / counts.sum(), means, covariances


def fit_gmm(data: np.ndarray, n_components: int, rng: np.random.Generator,
            settings: EmSettings = EmSettings()) -> EmResult:
    """Maximum-likelihood Gaussian mixture by expectation-maximisation.

    Args:
        data: Samples, shape (N, D).
        n_components: K.
        rng: Seeded generator for the k-means++ initialisations.
        settings: Iteration limits, tolerance, covariance floor, restarts.

    Returns:
        The restart with the highest mean log-likelihood.
    """
    data = np.asarray(data, dtype=float)
    if data.ndim != 2 or data.shape[0] < n_components:
        raise InvalidMixtureError(f"need at least {n_components} samples of shape (N, D), got {data.shape}")
    # EM's products are thin (N × 6 by 6 × K): threaded BLAS only adds
    # contention (20× slower on a loaded 2-core machine), so one thread.
    with threadpool_limits(limits=1, user_api="blas"):
        return _fit_gmm(data, n_components, rng, settings)


def _fit_gmm(data: np.ndarray, n_components: int, rng: np.random.Generator, settings: EmSettings) -> EmResult:
    centre = data.mean(axis=0)
    features = _QuadraticFeatures(data - centre)
    best: EmResult | None = None
    for _ in range(settings.restarts):
        labels = _kmeans_labels(features.data, n_components, settings.kmeans_iterations, rng)
        responsibilities = np.zeros((data.shape[0], n_components))
        responsibilities[np.arange(data.shape[0]), labels] = 1.0
        weights, means, covariances = features.m_step(responsibilities, settings.covariance_floor)
        previous = -np.inf
        converged = False
        iteration = 0
        for iteration in range(1, settings.max_iterations + 1):
            log_components = features.log_components(weights, means, covariances)
            log_p = logsumexp_rows(log_components)
            mean_log_likelihood = float(log_p.mean())
            if mean_log_likelihood - previous < settings.tolerance:
                converged = True
                break
            previous = mean_log_likelihood
            weights, means, covariances = features.m_step(np.exp(log_components - log_p[:, None]),
                                                          settings.covariance_floor)
        else:
            mean_log_likelihood = float(logsumexp_rows(features.log_components(weights, means, covariances)).mean())
        mixture = GaussianMixture(weights, means + centre, covariances)
        if best is None or mean_log_likelihood > best.mean_log_likelihood:
            best = EmResult(mixture, mean_log_likelihood, iteration, converged)
    return best
