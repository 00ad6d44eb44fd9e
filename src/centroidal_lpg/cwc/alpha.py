"""Choosing the inner scaling alpha (paper Sec. IV-C).

* ``QuadraticCwc.guaranteed_alpha`` (about 1/5 in 6D): certified, no test.
* ``inscribed_alpha``: the exact largest alpha inside the linear CWC, from
  its H-representation (so inside the exact CWC too); rigorous, needs the
  double description.
* ``tune_alpha``: the paper's on-line dichotomy against the exact cone,
  testing sampled boundary wrenches of K(alpha) with the SOCP membership
  test; fast, but only as good as its samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .dual_newton import PaddedNewton
from .exact import ExactCwc
from .linear import LinearCwc
from .quadratic import QuadraticCwc


def inscribed_alpha(cone: QuadraticCwc, linear: LinearCwc) -> float:
    """Largest alpha with ``K(alpha)`` inside the linear CWC.

    For a facet ``h . w <= 0`` with ``h_z = basis^T h``, the maximum of
    ``h_z . z`` over ``K(alpha)`` on the plane ``d . z = 1`` is
    ``h_z . d + alpha ||Q^+ h_z||``, hence
    ``alpha <= -h_z . d / ||Q^+ h_z||`` for every facet.
    """
    facets = linear.inequalities @ cone.basis  # (m, r)
    pseudo_inverse = np.linalg.pinv(cone.shape, rcond=1e-10, hermitian=True)
    reach = np.linalg.norm(facets @ pseudo_inverse, axis=1)
    depth = -(facets @ cone.direction)
    if (depth <= 0).any():
        return 0.0
    return float(np.min(depth / np.maximum(reach, 1e-300)))


def sphere_directions(count: int, dimension: int, seed: int = 0) -> np.ndarray:
    """``count`` seeded uniform unit vectors of R^dimension, shape (count, dimension)."""
    samples = np.random.default_rng(seed).normal(size=(count, dimension))
    return samples / np.linalg.norm(samples, axis=1, keepdims=True)


@dataclass(frozen=True)
class AlphaTuning:
    """Result of ``tune_alpha``.

    Attributes:
        alpha: Largest tested alpha whose sampled boundary is in the exact CWC
            (the lower bound when even it fails).
        lower_inside: Whether the lower bound itself passed.
        socp_solves: Membership SOCPs solved.
    """

    alpha: float
    lower_inside: bool
    socp_solves: int


def tune_alpha(cone: QuadraticCwc, exact: ExactCwc, lower: float | None = None, upper: float | None = None,
               iterations: int = 6, samples: int = 32, seed: int = 0,
               newton: PaddedNewton | None = None) -> AlphaTuning:
    """Dichotomy on alpha against the exact CWC (paper Sec. IV-C).

    Each test checks ``samples`` seeded boundary wrenches of ``K(alpha)``
    (``QuadraticCwc.boundary``) for membership in the exact CWC, stopping at
    the first one outside.

    Args:
        cone: The quadratic cone.
        exact: The exact CWC of the same contacts and reference point.
        lower: Lower end (default ``cone.guaranteed_alpha``).
        upper: Upper end (default ``cone.symmetric_alpha``, 1/sqrt(5) in 6D).
        iterations: Bisection steps (the bracket shrinks by 2^iterations).
        samples: Boundary wrenches per test.
        seed: Seed of the boundary samples.
        newton: The dual Newton solve of the exact cone's distributions
            (``ExactCwc.undecided``): a boundary wrench it distributes is
            inside without an SOCP. A Newton distribution is a certificate
            (forces in their cones reproducing the wrench), so the verdicts
            are the SOCPs' except where an SOCP ends ``AlmostSolved``, which
            ``ExactCwc.margin`` counts as outside: there the alpha can be
            larger (docs/experiments.md).
    """
    low = cone.guaranteed_alpha if lower is None else lower
    high = cone.symmetric_alpha if upper is None else upper
    directions = sphere_directions(samples, cone.rank - 1, seed)
    solves = 0

    def inside(alpha: float) -> bool:
        nonlocal solves
        wrenches = cone.boundary(directions, alpha)
        # the certified-inside ones need no SOCP (batched: one wrench at a time was 1.5x slower)
        for k in (exact.undecided(wrenches, newton=newton) if newton is not None else range(len(wrenches))):
            solves += 1
            if not exact.contains(wrenches[k]):
                return False
        return True

    if inside(high):
        return AlphaTuning(high, True, solves)
    lower_inside = inside(low)
    if not lower_inside:
        return AlphaTuning(low, False, solves)
    for _ in range(iterations):
        middle = 0.5 * (low + high)
        if inside(middle):
            low = middle
        else:
            high = middle
    return AlphaTuning(low, True, solves)
