"""The linear CWC (LWC): the cone spanned by the rays of the linearised
friction cones, in H-representation by double description (pycddlib < 3),
as used by [29], [41] of the paper and compared in its Table II.

The paper warns that the double description is numerically unstable for 2
contacts and more, and it is: in floating point, cdd stops with "numerical
inconsistency" for TALOS on both feet, and for feet + one gripper it returns
99 inequalities where the exact cone has about 330, so its cone wrongly
accepts some wrenches outside the rays' cone (tests/test_cwc_linear.py
shows it). The default is therefore exact rational arithmetic (GMP) on the
unit rays rounded to ``RATIONAL_DIGITS`` decimals (a perturbation of about
1e-7 of the cone); ``arithmetic="float"`` keeps the fast, unreliable variant
for comparison.

Real contact sets are degenerate (the corners of a sole are coplanar and
share a normal), and the rounding turns one facet into several, or adds
slivers supported by rays that span less than a hyperplane. The rows are
therefore identified by the original rays they are tight on (within
``FACET_TOLERANCE``): rows tight on rays spanning less than a hyperplane of
the span are dropped (they support lower-dimensional faces, so the facets
imply them) and rows tight on the same rays are kept once.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from fractions import Fraction

import cdd
import numpy as np

from ..exceptions import SolverError
from .rays import make_contact_set, wrench_rays, wrench_span

RATIONAL_DIGITS = 7
"""Decimals kept of each unit ray for the exact-arithmetic double description."""

FACET_TOLERANCE = 1e-6
"""A unit ray is on a unit row's hyperplane when ``|row . ray|`` is below this."""

ZERO_ROW = 1e-12
"""Rows of the H-representation with a smaller norm are dropped (cdd emits
the trivial row ``1 >= 0`` for a cone given with its apex)."""


@dataclass(frozen=True)
class LinearCwc:
    """``{w : H w <= 0, E w = 0}``, the cone spanned by the rays.

    Attributes:
        inequalities: Unit rows H, shape (m, 6).
        equalities: Unit rows E, shape (e, 6) (e = 0 unless the contacts
            span less than 6D, e.g. one or two point contacts).
        rays: The generating rays as columns, shape (6, M).
        reference_point: Torque reference point [m], shape (3,).
        compute_time_s: Wall time of the double description [s].
        arithmetic: ``fraction`` (exact) or ``float`` (see module docstring).
    """

    inequalities: np.ndarray
    equalities: np.ndarray
    rays: np.ndarray
    reference_point: np.ndarray
    compute_time_s: float
    arithmetic: str

    @property
    def H(self) -> np.ndarray:  # noqa: N802 (the paper's and the issue's name)
        """The inequality matrix, ``H w <= 0`` (same as ``inequalities``)."""
        return self.inequalities

    @property
    def inequality_count(self) -> int:
        """Number m of inequalities (facets)."""
        return len(self.inequalities)

    def margin(self, wrench: np.ndarray) -> np.ndarray | float:
        """``-max_i H_i w`` (>= 0 inside) ignoring equalities, for (6,) or (M, 6)."""
        value = -(np.asarray(wrench, dtype=float) @ self.inequalities.T).max(axis=-1)
        return float(value) if np.ndim(value) == 0 else value

    def contains(self, wrench: np.ndarray, tol: float = 1e-9) -> bool | np.ndarray:
        """Whether ``w`` satisfies every row (tolerance relative to ``||w||``)."""
        wrench = np.asarray(wrench, dtype=float)
        scale = tol * np.linalg.norm(wrench, axis=-1)
        inside = self.margin(wrench) >= -scale
        if len(self.equalities):
            inside &= np.abs(wrench @ self.equalities.T).max(axis=-1) <= scale
        return bool(inside) if np.ndim(inside) == 0 else inside

    def ray_extent(self, origin_wrench: np.ndarray, direction_wrench: np.ndarray) -> float:
        """Largest s with ``w0 + s v`` in the cone (``inf`` if unbounded);
        w0 must be inside and v in the span."""
        rate = self.inequalities @ np.asarray(direction_wrench, dtype=float)
        room = -(self.inequalities @ np.asarray(origin_wrench, dtype=float))
        growing = rate > 1e-15
        return float(np.min(room[growing] / rate[growing])) if growing.any() else float("inf")


def _double_description(rays: np.ndarray, arithmetic: str) -> np.ndarray:
    """Unit rows A (a . z >= 0) of the cone spanned by ``rays`` (r, M) in R^r."""
    dim = rays.shape[0]
    if arithmetic == "float":
        generators = [[0.0] + list(ray) for ray in rays.T]
        apex = [1.0] + [0.0] * dim
    else:
        scale = 10 ** RATIONAL_DIGITS
        generators = [[0] + [Fraction(int(v), scale) for v in np.round(ray * scale)] for ray in rays.T]
        apex = [1] + [0] * dim
    matrix = cdd.Matrix([apex] + generators, number_type=arithmetic)
    matrix.rep_type = cdd.RepType.GENERATOR
    h_representation = cdd.Polyhedron(matrix).get_inequalities()
    # cdd rows are (b, a) meaning b + a . z >= 0; for a cone b = 0. The rays
    # span R^r, so there are no equality rows (lin_set).
    rows = np.array([[float(v) for v in row] for row in h_representation[:]], dtype=float)
    rows = rows.reshape(-1, dim + 1)[:, 1:]
    norms = np.linalg.norm(rows, axis=1)
    return rows[norms > ZERO_ROW] / norms[norms > ZERO_ROW, None]


def _facets(rows: np.ndarray, rays: np.ndarray) -> np.ndarray:
    """Rows that are facets of the cone of ``rays`` (r, M), one per facet."""
    dim = rays.shape[0]
    kept, seen = [], set()
    for row in rows:
        tight = np.abs(row @ rays) <= FACET_TOLERANCE
        signature = tight.tobytes()
        if signature in seen or np.linalg.matrix_rank(rays[:, tight], tol=FACET_TOLERANCE) < dim - 1:
            continue
        seen.add(signature)
        kept.append(row)
    return np.array(kept).reshape(-1, dim)


def linear_cwc_from_rays(rays: np.ndarray, reference_point: np.ndarray, arithmetic: str = "fraction") -> LinearCwc:
    """Double description of the cone spanned by ``rays`` (6, M), unit columns.

    The description is computed in coordinates of the rays' span (so that the
    rounding of the exact variant cannot leave the span) and mapped back; the
    complement of the span gives the equality rows.

    Raises:
        SolverError: cdd's floating-point arithmetic found an inconsistency.
    """
    if arithmetic not in ("fraction", "float"):
        raise ValueError(f"arithmetic must be 'fraction' or 'float', got {arithmetic!r}")
    start = time.perf_counter()
    basis = wrench_span(rays)
    rays_in_span = basis.T @ rays
    rays_in_span /= np.linalg.norm(rays_in_span, axis=0)
    try:
        rows_in_span = _double_description(rays_in_span, arithmetic)
    except RuntimeError as error:  # cdd: "Numerical inconsistency is found. Use the GMP exact arithmetic."
        raise SolverError("numerical_inconsistency", 0, f"cdd ({arithmetic}): {error}") from error
    rows_in_span = _facets(rows_in_span, rays_in_span)
    inequalities = -rows_in_span @ basis.T
    inequalities /= np.linalg.norm(inequalities, axis=1, keepdims=True)
    left, _, _ = np.linalg.svd(basis, full_matrices=True)
    equalities = left[:, basis.shape[1]:].T
    return LinearCwc(inequalities=inequalities, equalities=equalities, rays=rays,
                     reference_point=np.asarray(reference_point, dtype=float).copy(),
                     compute_time_s=time.perf_counter() - start, arithmetic=arithmetic)


def linear_cwc(points_world, normals_world, mu, reference_point=None, rays_per_cone: int = 4,
               arithmetic: str = "fraction") -> LinearCwc:
    """Linear CWC of point contacts, by double description.

    Args:
        points_world: Contact points [m], shape (N, 3).
        normals_world: Contact normals, shape (N, 3).
        mu: Friction coefficient(s), scalar or (N,).
        reference_point: Torque reference point [m] (world origin if None).
        rays_per_cone: Rays of each inscribed friction pyramid (paper: 4).
        arithmetic: ``fraction`` (exact, default) or ``float`` (see module docstring).

    Raises:
        SolverError: Floating-point cdd found a numerical inconsistency.
    """
    contacts = make_contact_set(points_world, normals_world, mu, reference_point)
    return linear_cwc_from_rays(wrench_rays(contacts, rays_per_cone), contacts.reference_point, arithmetic)
