"""Directions of the quadratic cone: QP (18) and the antipodal-point update
(paper Sec. IV-B steps i and iii)."""

from __future__ import annotations

import numpy as np
import proxsuite

from ..exceptions import SolverError
from .ellipsoid import Ellipsoid

QP_MAX_ITERATIONS = 100
"""Cap on ProxSuite iterations: a feasible QP (18) converges in tens; an
infeasible one (a cone that is not pointed) would otherwise run for minutes."""

RAY_MARGIN = 1e-3
"""Lower bound on ``lambda_i . d`` in QP (18): the strict ``> 0`` made
numerically meaningful for unit rays and a direction of norm about 1."""


def initial_direction(rays: np.ndarray) -> np.ndarray:
    """QP (18): ``min_d 1/2 sum_i ||d - lambda_i||^2  s.t.  Lambda^T d >= margin``.

    The direction closest to the rays' mean whose normal plane cuts every ray
    on its positive side, solved with ProxSuite (dense).

    Args:
        rays: Rays as columns, shape (r, M).

    Returns:
        Unit direction d, shape (r,).

    Raises:
        SolverError: The rays do not span a pointed cone (no such d).
    """
    dim, count = rays.shape
    qp = proxsuite.proxqp.dense.QP(dim, 0, count)
    qp.settings.eps_abs = 1e-9
    qp.settings.max_iter = QP_MAX_ITERATIONS
    qp.settings.max_iter_in = QP_MAX_ITERATIONS
    qp.settings.verbose = False
    qp.init(count * np.eye(dim), -rays.sum(axis=1), None, None, np.ascontiguousarray(rays.T),
            np.full(count, RAY_MARGIN), np.full(count, 1e20))
    qp.solve()
    direction = qp.results.x
    status = qp.results.info.status
    if status != proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED or (rays.T @ direction).min() <= 0.0:
        raise SolverError("not_pointed", qp.results.info.iter,
                          f"QP (18) found no direction cutting every ray ({status}): the contact cone is not pointed")
    return direction / np.linalg.norm(direction)


def plane_basis(direction: np.ndarray) -> np.ndarray:
    """Orthonormal basis (r, r - 1) of the hyperplane orthogonal to ``direction``."""
    _, _, right = np.linalg.svd(direction.reshape(1, -1))
    return right[1:].T


def antipodal_direction(direction: np.ndarray, plane: np.ndarray, ellipsoid: Ellipsoid) -> np.ndarray:
    """Direction on which the cone over an ellipse of the plane is centred.

    The ellipsoid lives in the plane ``{z : direction . z = 1}`` with
    coordinates ``z = direction + plane x``. For each principal axis its two
    end points a+ and a- (antipodal points) define the bisecting hyperplane
    through the apex that reflects the ray of a+ onto the ray of a-, with
    normal ``a+/|a+| - a-/|a-|``. The new direction is the intersection of
    these r - 1 hyperplanes (paper Sec. IV-B step iii, Fig. 7c).

    Returns:
        Unit direction (r,), on the same side as ``direction``.
    """
    lengths, axes = ellipsoid.semi_axes()
    centre = direction + plane @ ellipsoid.centre
    ends = plane @ (axes * lengths)  # (r, r - 1): semi-axis vectors in R^r
    plus = centre[:, None] + ends
    minus = centre[:, None] - ends
    normals = plus / np.linalg.norm(plus, axis=0) - minus / np.linalg.norm(minus, axis=0)
    _, _, right = np.linalg.svd(normals.T)
    new_direction = right[-1]
    return new_direction if new_direction @ direction > 0 else -new_direction
