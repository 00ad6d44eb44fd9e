"""Minimum-norm force distributions by a semismooth Newton method on the dual.

The distribution program of the exact CWC,

    min 1/2 ||f||^2   s.t.   G f = w,   f_k in K_k (Coulomb cones),

has a 6D dual: f = Pi_K(G^T lambda), with lambda minimising the convex, C^1
function theta(lambda) = 1/2 ||Pi_K(G^T lambda)||^2 - lambda . w, whose
gradient G Pi_K(G^T lambda) - w is piecewise smooth. Newton steps on it with
the generalised Jacobian G dPi G^T (a sum of per-point blocks, rank 2 on
a cone's boundary), from the least-norm multiplier (``G^T lambda_0 = G^+ w``),
converge in a few steps; a fixed number of them is unrolled into one CasADi
function of (G, normals, mu, w), so that it compiles to C once per number of
contact points and serves every contact set. Its
forces are exactly in their cones (a projection onto them); whether they
reproduce the wrench is the returned residual, and a caller hands the
wrenches it did not converge on (outside the CWC, or an unlucky active set)
to the SOCP.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np

NEWTON_STEPS = 4
"""Steps unrolled in one call. From the least-norm start 86-94 % of 400
seeded wrenches per contact set converge within 4
(``tests/benchmarks/bench_distribution.py``); a call that ends above the
tolerance is continued."""

NEWTON_CALLS = 3
"""Calls at most: on the TALOS feet, feet + grippers and a two-point contact
none of those wrenches needed more than 9 steps."""

RESIDUAL_TOLERANCE = 1e-11
"""Largest accepted ``||G f - w||`` for a unit wrench."""

_TANGENTIAL_FLOOR = 1e-40
"""Added under the square root of ||v_t||^2: keeps ||v_t|| and 1/||v_t||
finite on the cone's axis, 1e-20 off in a force of order 1."""


@dataclass(frozen=True)
class _ConePieces:
    """What the projection on a Coulomb cone and its Jacobian are made of."""

    inside: ca.SX  # 1 if v is in the cone
    boundary: ca.SX  # 1 if v projects on the boundary (neither inside nor in the polar cone)
    scale: ca.SX  # s of the boundary projection s e
    edge: ca.SX  # e = n + mu u, u the unit tangential direction of v
    across: ca.SX  # b = n x u
    ratio: ca.SX  # mu s / ||v_t||


def _cone_pieces(vector: ca.SX, normal: ca.SX, mu: ca.SX) -> _ConePieces:
    normal_part = ca.dot(normal, vector)
    tangential = vector - normal_part * normal
    tangential_norm = ca.sqrt(ca.dot(tangential, tangential) + _TANGENTIAL_FLOOR)
    direction = tangential / tangential_norm
    scale = (normal_part + mu * tangential_norm) / (1 + mu**2)
    inside = tangential_norm <= mu * normal_part
    boundary = ca.logic_not(inside) * (mu * tangential_norm > -normal_part)
    return _ConePieces(inside, boundary, scale, normal + mu * direction, ca.cross(normal, direction),
                       mu * scale / tangential_norm)


def _projection(pieces: _ConePieces, vector: ca.SX) -> ca.SX:
    return pieces.inside * vector + pieces.boundary * pieces.scale * pieces.edge


def _sandwiched_jacobian(pieces: _ConePieces, mu: ca.SX, left: ca.SX, inside_block: ca.SX) -> ca.SX:
    """``A dPi A^T`` for a matrix A with 3 columns, ``inside_block = A A^T``:
    the rank-2 boundary piece is applied through ``A e`` and ``A b``."""
    left_edge, left_across = left @ pieces.edge, left @ pieces.across
    boundary = left_edge @ left_edge.T / (1 + mu**2) + pieces.ratio * (left_across @ left_across.T)
    return pieces.inside * inside_block + pieces.boundary * boundary


def project_on_cone(vector: ca.SX, normal: ca.SX, mu: ca.SX) -> ca.SX:
    """Euclidean projection of a 3D vector on the Coulomb cone
    ``||v - (n . v) n|| <= mu n . v`` (unit ``normal``).

    Inside the cone v maps to itself, inside its polar cone to 0, elsewhere
    onto the boundary ray through v's tangential direction u, as
    ``s (n + mu u)``, ``s = (n . v + mu ||v_t||) / (1 + mu^2)``.
    """
    return _projection(_cone_pieces(vector, normal, mu), vector)


def projection_jacobian(vector: ca.SX, normal: ca.SX, mu: ca.SX) -> ca.SX:
    """dPi/dv of :func:`project_on_cone` (3x3): the identity inside, zero in
    the polar cone, and on the boundary the rank-2
    ``e e^T / (1 + mu^2) + (mu s / ||v_t||) b b^T``, ``e = n + mu u``,
    ``b = n x u`` (the Newton solve's blocks are ``G_k dPi G_k^T`` of it)."""
    return _sandwiched_jacobian(_cone_pieces(vector, normal, mu), mu, ca.SX.eye(3), ca.SX.eye(3))


def newton_distribution_function(point_count: int, steps: int = NEWTON_STEPS) -> ca.Function:
    """``steps`` dual Newton steps for contact sets of ``point_count`` points.

    Returns:
        ``dual_newton_<N>(G (6, 3N), normals (3, N), mu (N), w (6),
        lambda (6), restart) -> (lambda, forces (3N), residual)``: from the
        least-norm multiplier if ``restart`` is 1, else from ``lambda``;
        forces stacked point by point, in the units of w (unit-norm w keeps
        the tolerances meaningful), and ``||G f - w||``. G must have full row
        rank, or zero rows where it does not (G and w in the coordinates of
        G's range, padded): the regularisation ``1e-14 trace(G G^T)`` then
        only acts on rows where the residual is exactly zero.
    """
    wrench_map = ca.SX.sym("wrench_map", 6, 3 * point_count)
    normals = ca.SX.sym("normals", 3, point_count)
    mu = ca.SX.sym("mu", point_count)
    wrench, start, restart = ca.SX.sym("wrench", 6), ca.SX.sym("multiplier", 6), ca.SX.sym("restart")
    vector, normal, friction = ca.SX.sym("v", 3), ca.SX.sym("n", 3), ca.SX.sym("mu")
    column = ca.SX.sym("column", 6, 3)
    gram = ca.SX.sym("gram", 6, 6)  # G_k G_k^T: the block where the cone is not active
    pieces = _cone_pieces(vector, normal, friction)
    # one point's force and its block of G dPi G^T
    point = ca.Function("cone_point", [column, gram, normal, friction, vector],
                        [_projection(pieces, vector), _sandwiched_jacobian(pieces, friction, column, gram)])
    columns = [wrench_map[:, 3 * k:3 * k + 3] for k in range(point_count)]
    grams = [c @ c.T for c in columns]
    regularisation = 1e-14 * ca.sumsqr(wrench_map) * ca.SX.eye(6)

    def forces_and_hessian(multiplier: ca.SX) -> tuple[ca.SX, ca.SX]:
        parts = [point(c, g, normals[:, k], mu[k], c.T @ multiplier)
                 for k, (c, g) in enumerate(zip(columns, grams))]
        return ca.vertcat(*[force for force, _ in parts]), sum(b for _, b in parts) + regularisation

    least_norm = ca.solve(sum(grams) + regularisation, wrench)
    multiplier = ca.if_else(restart > 0.5, least_norm, start)
    for _ in range(steps):
        forces, hessian = forces_and_hessian(multiplier)
        residual = wrench - wrench_map @ forces
        # a converged multiplier stays: where G dPi G^T is singular on the span
        # (few points, all cones active), a step on a 1e-16 residual can diverge
        step = ca.if_else(ca.norm_2(residual) <= RESIDUAL_TOLERANCE, ca.DM.zeros(6), ca.solve(hessian, residual))
        multiplier = multiplier + step
    forces, _ = forces_and_hessian(multiplier)
    return ca.Function(f"dual_newton_{point_count}", [wrench_map, normals, mu, wrench, start, restart],
                       [multiplier, forces, ca.norm_2(wrench - wrench_map @ forces)],
                       ["wrench_map", "normals", "mu", "wrench", "multiplier_start", "restart"],
                       ["multiplier", "forces", "residual"])


class PaddedNewton:
    """The dual Newton solve (:func:`newton_distribution_function`, called up
    to ``NEWTON_CALLS`` times) applied to the wrenches of any set of up to M
    contact points, one wrench at a time.

    Args:
        function: ``dual_newton_<M>``, or anything called the same way and
            returning the same outputs (e.g. its compiled form,
            ``ocp.compiled.NativeFunction``: 20-25 us a wrench, against
            85-100 us through CasADi's own call of the same library,
            ``tests/benchmarks/bench_distribution.py``); sets of fewer than
            M points are padded with points that carry no force (zero
            columns in G).
        capacity: M.
    """

    def __init__(self, function: Callable[..., tuple], capacity: int) -> None:
        self.function = function
        self.capacity = capacity

    def __call__(self, wrench_map: np.ndarray, normals: np.ndarray, mu: np.ndarray,
                 wrenches: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Forces (n, N, 3) and residuals (n,) of unit wrenches (n, 6) on a set of N points.

        Args:
            wrench_map: G (6, 3N), full row rank or zero rows where it is not.
            normals: Unit normals (N, 3).
            mu: Friction coefficients (N,).
            wrenches: In the coordinates of ``wrench_map``'s rows.
        """
        size = len(normals)
        if size > self.capacity:
            raise ValueError(f"the dual Newton solve handles {self.capacity} contact points, the set has {size}")
        # column-major, as the generated C reads them: no copy per call
        padded_map = np.zeros((6, 3 * self.capacity), order="F")
        padded_map[:, :3 * size] = wrench_map
        padded_normals = np.zeros((3, self.capacity), order="F")
        padded_normals[2] = 1.0
        padded_normals[:, :size] = normals.T
        padded_mu = np.ones(self.capacity)
        padded_mu[:size] = mu
        forces = np.empty((len(wrenches), size, 3))
        residuals = np.empty(len(wrenches))
        for k, wrench in enumerate(wrenches):
            multiplier, restart = np.zeros(6), 1.0
            for _ in range(NEWTON_CALLS):
                multiplier, node_forces, residual = self.function(padded_map, padded_normals, padded_mu, wrench,
                                                                  multiplier, restart)
                residual, restart = float(np.asarray(residual).reshape(-1)[0]), 0.0
                if residual <= RESIDUAL_TOLERANCE:
                    break
            forces[k] = np.asarray(node_forces).reshape(self.capacity, 3)[:size]
            residuals[k] = residual
        return forces, residuals
