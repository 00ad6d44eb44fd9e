"""Kernel density estimate with isotropic Gaussian kernels: the ground truth
the mixtures are compared with (paper Sec. III-B2)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def silverman_bandwidth(points: np.ndarray) -> float:
    """Silverman's rule of thumb for one isotropic bandwidth [m].

    h = (4 / (D + 2))^(1/(D+4)) · N^(-1/(D+4)) · σ̄, with σ̄ the root of the mean
    per-axis sample variance (so that one scalar serves every axis).

    Args:
        points: Samples, shape (N, D).
    """
    n, dim = points.shape
    sigma = math.sqrt(float(np.mean(np.var(points, axis=0, ddof=1))))
    return (4.0 / (dim + 2.0)) ** (1.0 / (dim + 4.0)) * n ** (-1.0 / (dim + 4.0)) * sigma


@dataclass(frozen=True)
class IsotropicKde:
    """p(x) = 1/N Σ_n N(x | x_n, h² I).

    Attributes:
        points: Kernel centres [m], shape (N, D).
        bandwidth: Kernel standard deviation h [m].
    """

    points: np.ndarray
    bandwidth: float

    @classmethod
    def from_samples(cls, points: np.ndarray) -> IsotropicKde:
        """KDE with :func:`silverman_bandwidth`."""
        points = np.asarray(points, dtype=float)
        return cls(points, silverman_bandwidth(points))

    @property
    def dim(self) -> int:
        """Dimension D."""
        return self.points.shape[1]

    def logpdf(self, x: np.ndarray, chunk: int = 256) -> np.ndarray:
        """log p(x), shape (...), for x of shape (..., D); cost O(N) per point."""
        x = np.asarray(x, dtype=float)
        centre = self.points.mean(axis=0)  # centred coordinates: less cancellation in |x - p|²
        points = self.points - centre
        flat = x.reshape(-1, self.dim) - centre
        scale = 1.0 / self.bandwidth ** 2
        log_norm = -math.log(len(points)) - 0.5 * self.dim * math.log(2.0 * math.pi * self.bandwidth ** 2)
        half_squared_points = 0.5 * scale * np.sum(points ** 2, axis=1)
        out = np.empty(flat.shape[0])
        for start in range(0, flat.shape[0], chunk):
            block = flat[start:start + chunk]
            # -|x - p|² / (2 h²), built in place on the cross product
            exponent = block @ (scale * points.T)
            exponent -= half_squared_points[None, :]
            exponent -= 0.5 * scale * np.sum(block ** 2, axis=1)[:, None]
            np.minimum(exponent, 0.0, out=exponent)
            shift = exponent.max(axis=1)
            exponent -= shift[:, None]
            np.exp(exponent, out=exponent)
            out[start:start + chunk] = np.log(exponent.sum(axis=1)) + shift
        return (out + log_norm).reshape(x.shape[:-1])

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """Draw n points from the KDE, shape (n, D)."""
        centres = self.points[rng.integers(len(self.points), size=n)]
        return centres + self.bandwidth * rng.standard_normal(centres.shape)

    def marginal(self, axes: tuple[int, ...]) -> IsotropicKde:
        """Marginal over the coordinates ``axes`` (exact: isotropic kernels)."""
        return IsotropicKde(self.points[:, list(axes)], self.bandwidth)
