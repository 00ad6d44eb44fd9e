"""Kullback-Leibler divergence: Monte Carlo estimate (Hershey & Olsen 2007,
the paper's [49]), the closed form between two Gaussians, and the choice of
the mixture size where the divergence stops improving (paper Fig. 3)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np


@dataclass(frozen=True)
class KlEstimate:
    """A Monte Carlo estimate of KL(p ‖ q).

    Attributes:
        value: Mean of log p(x_i) − log q(x_i) over x_i ~ p [nats].
        stderr: Its standard error [nats].
        n_samples: Number of draws.
    """

    value: float
    stderr: float
    n_samples: int


def kl_from_log_densities(log_p: np.ndarray, log_q: np.ndarray) -> KlEstimate:
    """KL(p ‖ q) from log p and log q evaluated at the same draws x_i ~ p."""
    ratios = np.asarray(log_p, float) - np.asarray(log_q, float)
    return KlEstimate(float(ratios.mean()), float(ratios.std(ddof=1) / math.sqrt(ratios.size)),
                      ratios.size)


def kl_monte_carlo(sample_p: Callable[[int, np.random.Generator], np.ndarray],
                   logpdf_p: Callable[[np.ndarray], np.ndarray],
                   logpdf_q: Callable[[np.ndarray], np.ndarray],
                   n_samples: int, rng: np.random.Generator) -> KlEstimate:
    """KL(p ‖ q) ≈ 1/M Σ log p(x_i)/q(x_i), x_i ~ p.

    Args:
        sample_p: ``sample_p(M, rng)`` draws M points from p, shape (M, D).
        logpdf_p: log p, vectorised over points.
        logpdf_q: log q, vectorised over points.
        n_samples: M.
        rng: Seeded generator.
    """
    x = sample_p(n_samples, rng)
    return kl_from_log_densities(logpdf_p(x), logpdf_q(x))


def kl_gaussians(mean_p: np.ndarray, cov_p: np.ndarray, mean_q: np.ndarray, cov_q: np.ndarray) -> float:
    """Closed-form KL(N(μ_p, Σ_p) ‖ N(μ_q, Σ_q)) [nats]."""
    dim = len(mean_p)
    inv_q = np.linalg.inv(cov_q)
    diff = np.asarray(mean_q) - np.asarray(mean_p)
    _, logdet_p = np.linalg.slogdet(cov_p)
    _, logdet_q = np.linalg.slogdet(cov_q)
    return 0.5 * float(np.trace(inv_q @ cov_p) + diff @ inv_q @ diff - dim + logdet_q - logdet_p)


def select_size(sizes: list[int], kl: list[float], stderr: list[float], relative_tolerance: float = 0.05) -> int:
    """The smallest mixture size past which the divergence stops improving.

    Picks the smallest K whose KL is within τ of the best one, with
    τ = max(relative_tolerance · (KL(K_min) − KL_best), 2 · stderr of the best):
    gains below 5 % of the total improvement, or below the Monte Carlo noise,
    are not worth more components (the paper's reading of Fig. 3; it also
    keeps EM over-fitting, where the KL rises again, out).

    Args:
        sizes: Candidate sizes, increasing.
        kl: KL estimate for each size [nats].
        stderr: Standard error of each estimate [nats].
        relative_tolerance: Share of the total improvement that counts as none.
    """
    kl = np.asarray(kl, float)
    best = int(np.argmin(kl))
    tolerance = max(relative_tolerance * (kl[0] - kl[best]), 2.0 * float(stderr[best]))
    return int(sizes[int(np.flatnonzero(kl <= kl[best] + tolerance)[0])])
