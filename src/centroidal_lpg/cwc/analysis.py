"""Comparing the quadratic, linear and exact cones (paper Sec. IV-D, Fig. 8).

Two kinds of numbers, both seeded:

* in the cone's full span (6D): the fraction of boundary wrenches of
  ``K(alpha)`` inside the exact CWC, and the volume of ``K(alpha)`` relative
  to the exact CWC, both cut by the plane ``d . z = 1`` (a cone's volume
  ratio is its section's); the exact section's volume is estimated by Monte
  Carlo inside the outer section (which contains it);
* in the 2D cross-section ``L_dot = 0, c_ddot_z = 0`` of Fig. 8 (torques
  about the CoM, vertical force m g): each cone's extent along a fan of
  horizontal directions (exact one by one SOCP per direction), then the same
  two ratios for the sections.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from tqdm import tqdm

from .alpha import sphere_directions
from .exact import ExactCwc
from .linear import LinearCwc
from .quadratic import QuadraticCwc


@dataclass(frozen=True)
class AlphaRow:
    """Quality of ``K(alpha)`` against the exact CWC.

    Attributes:
        alpha: The inner scaling.
        inside_fraction: Fraction of sampled boundary wrenches (6D) inside
            the exact CWC.
        volume_ratio: Volume of ``K(alpha)`` over the exact CWC's (6D).
        section_inside_fraction: Same as ``inside_fraction`` on the Fig. 8
            cross-section's boundary.
        section_area_ratio: Area of the Fig. 8 cross-section over the exact one's.
    """

    alpha: float
    inside_fraction: float
    volume_ratio: float
    section_inside_fraction: float
    section_area_ratio: float


@dataclass(frozen=True)
class Section:
    """Extents of each cone along a fan of directions of the cross-section.

    Attributes:
        angles: Directions of the fan [rad], shape (K,), in the (f_x, f_y) plane.
        origin_wrench: The section's centre ``(0, 0, m g, 0, 0, 0)``.
        exact: Exact extents [N], shape (K,).
        linear: Linear CWC extents [N], shape (K,).
        quadratic: Extents of ``K(alpha)`` [N] by alpha, each (K,).
    """

    angles: np.ndarray
    origin_wrench: np.ndarray
    exact: np.ndarray
    linear: np.ndarray
    quadratic: dict[float, np.ndarray]

    def polygon(self, extents: np.ndarray) -> np.ndarray:
        """Boundary points (K, 2) [N] of a section from its extents."""
        return extents[:, None] * np.column_stack([np.cos(self.angles), np.sin(self.angles)])


def polygon_area(extents: np.ndarray, angles: np.ndarray) -> float:
    """Area of the star-shaped polygon with radii ``extents`` at uniformly spaced ``angles``."""
    step = 2.0 * np.pi / len(angles)
    return float(0.5 * np.sin(step) * np.sum(extents * np.roll(extents, -1)))


def cross_section(cone: QuadraticCwc, exact: ExactCwc, linear: LinearCwc, origin_wrench: np.ndarray,
                  alphas: tuple[float, ...], directions: int = 120, progress: bool = False) -> Section:
    """Extents of the exact, linear and quadratic cones along ``directions``
    horizontal force directions from ``origin_wrench`` (torques fixed)."""
    angles = 2.0 * np.pi * np.arange(directions) / directions
    fan = np.zeros((directions, 6))
    fan[:, 0], fan[:, 1] = np.cos(angles), np.sin(angles)
    exact_extents = np.array([exact.ray_extent(origin_wrench, v)
                              for v in tqdm(fan, desc="exact section (SOCP)", disable=not progress, leave=False)])
    linear_extents = np.array([linear.ray_extent(origin_wrench, v) for v in fan])
    quadratic = {a: np.array([cone.ray_extent(origin_wrench, v, a) for v in fan]) for a in alphas}
    return Section(angles, np.asarray(origin_wrench, dtype=float), exact_extents, linear_extents, quadratic)


def exact_volume_fraction(cone: QuadraticCwc, exact: ExactCwc, samples: int, seed: int = 0,
                          progress: bool = False) -> float:
    """Monte Carlo estimate of vol(exact section) / vol(outer section) on ``d . z = 1``."""
    dim = cone.rank - 1
    rng = np.random.default_rng(seed)
    radii = rng.uniform(size=samples) ** (1.0 / dim)  # uniform in the unit ball
    directions = sphere_directions(samples, dim, seed + 1)
    boundary = cone.boundary(directions, 1.0)
    axis_wrench = cone.direction_wrench
    points = axis_wrench + radii[:, None] * (boundary - axis_wrench)
    inside = [exact.contains(w) for w in tqdm(points, desc="exact volume (SOCP)", disable=not progress, leave=False)]
    return float(np.mean(inside))


def alpha_rows(cone: QuadraticCwc, exact: ExactCwc, section: Section, alphas: tuple[float, ...],
               boundary_samples: int = 200, volume_samples: int = 1000, seed: int = 0,
               progress: bool = False) -> list[AlphaRow]:
    """``AlphaRow`` for each alpha (``section`` must hold extents for them)."""
    fraction = exact_volume_fraction(cone, exact, volume_samples, seed, progress)
    directions = sphere_directions(boundary_samples, cone.rank - 1, seed + 2)
    exact_area = polygon_area(section.exact, section.angles)
    rows = []
    for a in alphas:
        boundary = cone.boundary(directions, a)
        inside = np.mean([exact.contains(w) for w in tqdm(boundary, desc=f"alpha {a} boundary (SOCP)",
                                                           disable=not progress, leave=False)])
        extents = section.quadratic[a]
        rows.append(AlphaRow(alpha=float(a), inside_fraction=float(inside),
                             volume_ratio=float(a ** (cone.rank - 1) / fraction) if fraction > 0 else float("inf"),
                             section_inside_fraction=float(np.mean(extents <= section.exact * (1 + 1e-6) + 1e-9)),
                             section_area_ratio=polygon_area(extents, section.angles) / exact_area))
    return rows
