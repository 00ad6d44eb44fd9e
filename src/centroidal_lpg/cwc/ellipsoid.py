"""Minimum-volume enclosing (Löwner-John) ellipsoids, paper problem (19).

Solved in the dual form of Khachiyan (1996): maximise ``log det X(u)`` with
``X(u) = sum_j u_j q_j q_j^T`` over weights ``u`` on the simplex, where the
``q_j`` are the points lifted to ``(x_j, 1)`` (free centre, dimension
k = n + 1) or the points themselves (centre fixed at the origin, k = n). We
use a primal-dual interior-point method on this concave problem (Newton
steps on the KKT system ``omega(u) + z = lambda 1``, ``u_j z_j = sigma mu``,
``sum u = 1`` with ``omega_j = q_j^T X(u)^-1 q_j``): about 10-15 iterations
for tens of points, whatever their arrangement.

Stated tolerance: iterations stop as soon as

    max_j omega_j(u) <= (1 + eps) k,

Khachiyan's certificate: the ellipsoid of ``u`` grown to contain every
point (we always rescale it so) has a volume within a factor
``(1 + eps)^(k / 2)`` of the minimum one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

DEFAULT_TOLERANCE = 1e-7
"""Default ``eps`` of the certificate above."""

_CENTRING = 0.1
"""Fraction sigma of the current complementarity targeted by each Newton step."""

_WARM_START_MIX = 0.1
"""Weight of the uniform weights mixed into a warm start (keeps every u_j > 0)."""

_STEP_TO_BOUNDARY = 0.99
"""Fraction of the step to the boundary of ``u, z > 0`` taken."""


@dataclass(frozen=True)
class Ellipsoid:
    """The ellipsoid ``{x : (x - centre)^T shape (x - centre) <= 1}``.

    Attributes:
        shape: Symmetric positive definite matrix A, shape (n, n).
        centre: Centre c, shape (n,).
        weights: Dual weights u (one per point, sum 1), shape (m,); the
            points with non-negligible weight touch the boundary.
        iterations: Interior-point iterations done.
        converged: Whether the tolerance was reached.
    """

    shape: np.ndarray
    centre: np.ndarray
    weights: np.ndarray
    iterations: int
    converged: bool

    def semi_axes(self) -> tuple[np.ndarray, np.ndarray]:
        """Semi-axis lengths (n,) (descending) and the unit axes as columns (n, n)."""
        eigenvalues, axes = np.linalg.eigh(self.shape)
        return 1.0 / np.sqrt(eigenvalues), axes

    def volume_factor(self) -> float:
        """``det(A)^(-1/2)``: the volume divided by the unit ball's."""
        return float(np.linalg.det(self.shape) ** -0.5)

    def contains(self, points: np.ndarray, tol: float = 1e-9) -> np.ndarray:
        """Which rows of ``points`` (m, n) lie in the ellipsoid, shape (m,)."""
        offsets = np.atleast_2d(points) - self.centre
        return np.einsum("mi,ij,mj->m", offsets, self.shape, offsets) <= 1.0 + tol


def minimum_volume_ellipsoid(points: np.ndarray, centred: bool = False, eps: float = DEFAULT_TOLERANCE,
                             weights: np.ndarray | None = None, max_iterations: int = 100) -> Ellipsoid:
    """Löwner-John ellipsoid of a point set.

    Args:
        points: Points as rows, shape (m, n); they must affinely span R^n
            (linearly if ``centred``).
        centred: Fix the centre at the origin (paper Sec. IV-B step iv)
            instead of optimising it (step ii, problem (19)).
        eps: Tolerance of the certificate (module docstring).
        weights: Warm start: the weights (m,) of a nearby problem (e.g. the
            same rays cut by a nearby plane); saves about a third of the
            iterations.
        max_iterations: Iteration cap (the result is then marked not converged).

    Raises:
        ValueError: The points do not span the space.
    """
    points = np.asarray(points, dtype=float)
    count, dim = points.shape
    lifted = points.T if centred else np.vstack([points.T, np.ones(count)])
    k = lifted.shape[0]
    u = np.full(count, 1.0 / count)
    if weights is not None:
        u = (1.0 - _WARM_START_MIX) * np.asarray(weights, dtype=float) / np.sum(weights) + _WARM_START_MIX * u
    moment = (lifted * u) @ lifted.T
    if np.linalg.cond(moment) > 1e12:
        raise ValueError(f"{count} points do not span R^{dim}" + (" linearly" if centred else " affinely"))
    moment_inv = np.linalg.inv(moment)
    omega = np.einsum("im,ij,jm->m", lifted, moment_inv, lifted)
    # Start on the central path's neighbourhood: z = lambda - omega > 0.
    multiplier = omega.max() + 1.0
    slack = multiplier - omega
    diagonal = np.arange(count)
    converged = False
    iteration = 0
    for iteration in range(max_iterations):
        gram = lifted.T @ moment_inv @ lifted
        omega = gram[diagonal, diagonal]
        if omega.max() <= (1.0 + eps) * k:
            converged = True
            break
        complementarity = u @ slack / count
        # Newton step on the KKT system; the multiplier is eliminated by a
        # Schur complement of the positive definite Hessian block.
        hessian = gram * gram
        hessian[diagonal, diagonal] += slack / u
        residual = omega + slack - multiplier + _CENTRING * complementarity / u - slack
        solved = np.linalg.solve(hessian, np.column_stack([residual, np.ones(count)]))
        dmultiplier = solved[:, 0].sum() / solved[:, 1].sum()
        du = solved[:, 0] - dmultiplier * solved[:, 1]
        dslack = (_CENTRING * complementarity - u * slack - slack * du) / u
        values = np.concatenate([u, slack])
        deltas = np.concatenate([du, dslack])
        shrinking = deltas < 0.0
        step = min(1.0, _STEP_TO_BOUNDARY * float(np.min(-values[shrinking] / deltas[shrinking]))) \
            if shrinking.any() else 1.0
        u = u + step * du
        slack = slack + step * dslack
        multiplier += step * dmultiplier
        moment_inv = np.linalg.inv((lifted * u) @ lifted.T)
    u = u / u.sum()
    if centred:
        centre = np.zeros(dim)
        shape = np.linalg.inv((points.T * u) @ points) / dim
    else:
        centre = points.T @ u
        shape = np.linalg.inv((points.T * u) @ points - np.outer(centre, centre)) / dim
    offsets = points - centre
    reach = np.einsum("mi,ij,mj->m", offsets, shape, offsets).max()
    shape = 0.5 * (shape + shape.T) / reach  # contains every point exactly, touches the farthest
    return Ellipsoid(shape, centre, u, iteration, converged)
