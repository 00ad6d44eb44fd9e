"""The exact centroidal wrench cone: membership, margin, force distribution
and ray extents as second-order cone programs solved with Clarabel (paper
Sec. IV-D).

A wrench w is in the exact CWC iff point forces f_k exist with ``G f = w``
(``rays.wrench_map``) and every f_k in its Coulomb cone
``||(t1 . f_k, t2 . f_k)|| <= mu_k n_k . f_k``. The cone is invariant to
positive scaling, so every program is solved for ``w / ||w||`` and the
tolerances below are relative.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import clarabel
import numpy as np
from scipy import sparse

from .dual_newton import RESIDUAL_TOLERANCE, PaddedNewton
from .rays import SPAN_TOLERANCE, ContactSet, make_contact_set, rotation_contact_to_world, wrench_map

MEMBERSHIP_TOLERANCE = 1e-7
"""Default slack accepted by ``contains`` (fraction of the unit wrench)."""

SLACK_FLOOR = -1.0
"""Lower bound on the uniform cone slack t in ``margin`` (keeps it bounded when
internal forces can grow without limit, e.g. hands pushing on opposite walls)."""

OFF_SPAN_TOLERANCE = 1e-6
"""Largest relative distance ``||w - P w|| / ||w||`` of a wrench to the span of
the contact wrenches still treated as in the span (and projected on it)."""

EXTENT_CAP = 1e6
"""Upper bound on ray extents (relative to ``||w0||``): larger means unbounded."""


def _solver(cost_quadratic, cost_linear, constraint_matrix, constraint_vector, cones) -> clarabel.DefaultSolver:
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.presolve_enable = False  # keeps the data updatable (``update(b=...)``)
    settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = 1e-9
    return clarabel.DefaultSolver(_csc(cost_quadratic), cost_linear, _csc(constraint_matrix), constraint_vector,
                                  cones, settings)


def _solve(cost_quadratic, cost_linear, constraint_matrix, constraint_vector, cones):
    solution = _solver(cost_quadratic, cost_linear, constraint_matrix, constraint_vector, cones).solve()
    return solution, solution.status == clarabel.SolverStatus.Solved


def _csc(matrix) -> sparse.csc_matrix:
    return matrix if isinstance(matrix, sparse.csc_matrix) else sparse.csc_matrix(matrix)


@dataclass(frozen=True)
class ForceDistribution:
    """Result of ``ExactCwc.distribution``.

    Attributes:
        forces_world: Point forces [N], shape (N, 3), world frame.
        residual: ``||G f - w||`` [wrench units].
    """

    forces_world: np.ndarray
    residual: float


class ExactCwc:
    """Exact CWC of a contact set, with its SOCP data built once.

    Args:
        contacts: The contact set (``rays.make_contact_set``).
    """

    def __init__(self, contacts: ContactSet) -> None:
        self.contacts = contacts
        self.wrench_map = wrench_map(contacts)
        left, singular, _ = np.linalg.svd(self.wrench_map, full_matrices=False)
        self.basis = left[:, singular > SPAN_TOLERANCE * singular[0]]
        n = contacts.size
        # SOC rows of contact k: (mu n . f, t1 . f, t2 . f) = cone_rows[3k:3k+3] f.
        self.cone_rows = np.zeros((3 * n, 3 * n))
        for k, (normal, mu) in enumerate(zip(contacts.normals_world, contacts.mu)):
            rotation = rotation_contact_to_world(normal)
            self.cone_rows[3 * k:3 * k + 3, 3 * k:3 * k + 3] = np.vstack([mu * normal, rotation[:, 0], rotation[:, 1]])
        self.cones = [clarabel.ZeroConeT(6)] + [clarabel.SecondOrderConeT(3)] * n
        self._margin_cones = self.cones + [clarabel.NonnegativeConeT(1)]
        self._distribution_solver: clarabel.DefaultSolver | None = None  # set up once, then only b changes

    # The distribution program's data, built on the first distribution (membership
    # tests never need it) and kept: an OCP solution asks for one per node.
    @cached_property
    def _least_norm(self) -> np.ndarray:
        return np.linalg.pinv(self.wrench_map)

    def prepare_distribution(self) -> None:
        """Build what ``distribute`` needs (the least-norm map, G in its range's
        coordinates) now rather than on its first call."""
        self._least_norm  # noqa: B018
        self._reduced_wrench_map  # noqa: B018

    @cached_property
    def _reduced_wrench_map(self) -> np.ndarray:
        """G in the coordinates of its range's basis, padded with zero rows to 6:
        off the range a Newton step is then exactly zero."""
        return self._to_reduced(self.wrench_map.T).T

    def _to_reduced(self, wrenches: np.ndarray) -> np.ndarray:
        reduced = np.zeros((len(wrenches), 6))
        reduced[:, :self.basis.shape[1]] = wrenches @ self.basis
        return reduced

    @cached_property
    def _distribution_matrices(self) -> tuple[sparse.csc_matrix, sparse.csc_matrix]:
        return (sparse.csc_matrix(np.eye(3 * self.contacts.size)),
                sparse.csc_matrix(np.vstack([self.wrench_map, -self.cone_rows])))

    @cached_property
    def _margin_program(self) -> tuple[sparse.csc_matrix, np.ndarray, sparse.csc_matrix]:
        """(P, q, A) of the margin program, x = (f, t) minimising the slack t
        added to every cone. Built once; every test sets up a fresh solver
        from them (Clarabel's ``update(b=...)`` rounds differently, and the
        tuned alphas must not depend on the order of the tests)."""
        size = 3 * self.contacts.size
        slack_column = np.zeros((size, 1))
        slack_column[0::3] = 1.0
        matrix = np.block([[self.wrench_map, np.zeros((6, 1))],
                           [-self.cone_rows, -slack_column],
                           [np.zeros((1, size)), -np.ones((1, 1))]])
        cost = np.zeros(size + 1)
        cost[-1] = 1.0
        return _csc(np.zeros((size + 1, size + 1))), cost, _csc(matrix)

    @classmethod
    def from_arrays(cls, points_world, normals_world, mu, reference_point=None) -> "ExactCwc":
        """Build from raw arrays (see ``rays.make_contact_set``)."""
        return cls(make_contact_set(points_world, normals_world, mu, reference_point))

    def off_span(self, wrench: np.ndarray) -> float:
        """Relative distance ``||w - P w|| / ||w||`` of w to the span of the contact wrenches."""
        wrench = np.asarray(wrench, dtype=float)
        norm = np.linalg.norm(wrench)
        return 0.0 if norm == 0.0 else float(np.linalg.norm(wrench - self.basis @ (self.basis.T @ wrench)) / norm)

    def margin(self, wrench: np.ndarray) -> float:
        """Largest uniform slack s with ``||f_t,k|| <= mu_k f_n,k - s`` for all k
        among distributions of ``w / ||w||`` (capped at ``-SLACK_FLOOR``).

        Returns:
            s > 0 strictly inside, 0 on the boundary, < 0 outside (down to
            ``SLACK_FLOOR``), ``-inf`` if w is out of the span of the contacts;
            1 for ``w = 0`` (the apex is in every cone).
        """
        wrench = np.asarray(wrench, dtype=float)
        norm = np.linalg.norm(wrench)
        if norm == 0.0:
            return 1.0
        if self.off_span(wrench) > OFF_SPAN_TOLERANCE:
            return -np.inf
        target = self.basis @ (self.basis.T @ wrench) / norm
        vector = np.concatenate([target, np.zeros(3 * self.contacts.size), [-SLACK_FLOOR]])
        solution, solved = _solve(*self._margin_program, vector, self._margin_cones)
        if not solved:
            return -np.inf
        return float(-solution.x[-1])

    def contains(self, wrench: np.ndarray, tol: float = MEMBERSHIP_TOLERANCE) -> bool:
        """Whether a force distribution of ``w`` exists (up to ``tol``, relative)."""
        return self.margin(wrench) >= -tol

    def distribution(self, wrench: np.ndarray, tol: float = MEMBERSHIP_TOLERANCE) -> ForceDistribution | None:
        """Minimum-norm force distribution of ``w``, or None if w is outside.

        Args:
            wrench: Wrench (6,) about the set's reference point.
            tol: Accepted relative violation of the friction cones.
        """
        wrench = np.asarray(wrench, dtype=float)
        norm = np.linalg.norm(wrench)
        size = 3 * self.contacts.size
        if norm == 0.0:
            return ForceDistribution(np.zeros((self.contacts.size, 3)), 0.0)
        if self.off_span(wrench) > OFF_SPAN_TOLERANCE:
            return None
        target = self.basis @ (self.basis.T @ wrench) / norm
        # The least-norm solution of G f = w, if it is in every cone, is the
        # program's optimum (no cone is active): one product instead of an SOCP.
        forces = self._least_norm @ target * norm
        if self._cone_violation(forces) > tol * norm:
            vector = np.concatenate([target, np.zeros(size)])
            if self._distribution_solver is None:
                quadratic, matrix = self._distribution_matrices
                self._distribution_solver = _solver(quadratic, np.zeros(size), matrix, vector, self.cones)
            else:
                self._distribution_solver.update(b=vector)
            solution = self._distribution_solver.solve()
            if solution.status != clarabel.SolverStatus.Solved:
                return None
            forces = np.asarray(solution.x) * norm
            if self._cone_violation(forces) > tol * norm:
                return None
        return ForceDistribution(forces.reshape(-1, 3), float(np.linalg.norm(self.wrench_map @ forces - wrench)))

    def distribute(self, wrenches: np.ndarray, tol: float = MEMBERSHIP_TOLERANCE,
                   newton: PaddedNewton | None = None) -> np.ndarray:
        """``distribution`` of many wrenches: point forces [N], shape (n, N, 3), NaN where none exists.

        The least-norm shortcut runs on all of them at once; only the wrenches
        whose least-norm forces leave a cone are solved on: by ``newton``
        when given, and by their own SOCP where it does not converge.

        Args:
            wrenches: Wrenches (n, 6) about the set's reference point.
            tol: Accepted relative violation of the friction cones.
            newton: The dual Newton solve, for at least this set's number of
                points; it runs on G and w in the coordinates of G's range.
        """
        wrenches = np.asarray(wrenches, dtype=float).reshape(-1, 6)
        result, pending = self._fast_distributions(wrenches, tol, newton)
        for k in pending:
            distribution = self.distribution(wrenches[k], tol)
            result[k] = np.nan if distribution is None else distribution.forces_world
        return result

    def _fast_distributions(self, wrenches: np.ndarray, tol: float, newton: PaddedNewton | None
                            ) -> tuple[np.ndarray, np.ndarray]:
        """Distributions of wrenches (n, 6) found without an SOCP: the least-norm
        forces where they are in every cone, else the dual Newton's where it
        converges. Returns the forces [N] (n, N, 3) and the indices of the
        wrenches left (off the span, or neither shortcut applied)."""
        norms = np.linalg.norm(wrenches, axis=1)
        projected = wrenches @ self.basis @ self.basis.T
        forces = projected @ self._least_norm.T
        off_span = np.linalg.norm(wrenches - projected, axis=1) > OFF_SPAN_TOLERANCE * norms
        cone_values = (forces @ self.cone_rows.T).reshape(len(wrenches), -1, 3)
        violation = (np.linalg.norm(cone_values[:, :, 1:], axis=2) - cone_values[:, :, 0]).max(axis=1)
        result = forces.reshape(len(wrenches), -1, 3)
        pending = np.nonzero(off_span | (violation > tol * norms))[0]
        solvable = pending[~off_span[pending]]
        if newton is not None and len(solvable):
            newton_forces, residual = newton(self._reduced_wrench_map, self.contacts.normals_world, self.contacts.mu,
                                             self._to_reduced(projected[solvable] / norms[solvable, None]))
            converged = residual <= RESIDUAL_TOLERANCE
            result[solvable[converged]] = newton_forces[converged] * norms[solvable[converged], None, None]
            pending = np.setdiff1d(pending, solvable[converged])
        return result, pending

    def undecided(self, wrenches: np.ndarray, tol: float = MEMBERSHIP_TOLERANCE,
                  newton: PaddedNewton | None = None) -> np.ndarray:
        """Indices of the wrenches (n, 6) whose membership needs an SOCP
        (``contains``): the others have a least-norm or dual Newton
        distribution (forces in their cones reproducing the wrench), so they
        are inside, certified."""
        return self._fast_distributions(np.asarray(wrenches, dtype=float).reshape(-1, 6), tol, newton)[1]

    def _cone_violation(self, forces: np.ndarray) -> float:
        """Largest ``||f_t,k|| - mu_k f_n,k`` over the contacts [N]."""
        cone_values = (self.cone_rows @ forces).reshape(-1, 3)
        return float((np.linalg.norm(cone_values[:, 1:], axis=1) - cone_values[:, 0]).max())

    def ray_extent(self, origin_wrench: np.ndarray, direction_wrench: np.ndarray) -> float:
        """Largest s with ``w0 + s v`` in the exact CWC (one SOCP).

        Args:
            origin_wrench: w0 (6,), inside the cone.
            direction_wrench: v (6,), in the span.

        Returns:
            s in the units of ``||v||`` relative to w0 (``inf`` if the ray
            stays in the cone, ``nan`` if w0 is outside).
        """
        origin = np.asarray(origin_wrench, dtype=float)
        direction = np.asarray(direction_wrench, dtype=float)
        scale = np.linalg.norm(origin)
        size = 3 * self.contacts.size
        # x = (f, s): maximise s subject to G f - s v = w0 / |w0|, s <= cap.
        matrix = np.block([[self.wrench_map, -direction[:, None]],
                           [-self.cone_rows, np.zeros((size, 1))],
                           [np.zeros((1, size)), np.ones((1, 1))]])
        vector = np.concatenate([origin / scale, np.zeros(size), [EXTENT_CAP]])
        cost = np.zeros(size + 1)
        cost[-1] = -1.0
        solution, solved = _solve(np.zeros((size + 1, size + 1)), cost, matrix, vector,
                                  self.cones + [clarabel.NonnegativeConeT(1)])
        if not solved:
            return float("nan")
        extent = float(solution.x[-1])
        return float("inf") if extent >= 0.999 * EXTENT_CAP else extent * scale


def exact_cwc_contains(wrench, points_world, normals_world, mu, reference_point=None,
                       tol: float = MEMBERSHIP_TOLERANCE) -> bool:
    """Whether ``w = (f, tau)`` (about ``reference_point``) is in the exact CWC.

    Args:
        wrench: Wrench (6,) [N, N m].
        points_world: Contact points [m], shape (N, 3).
        normals_world: Contact normals, shape (N, 3).
        mu: Friction coefficient(s), scalar or (N,).
        reference_point: Torque reference point [m] (world origin if None).
        tol: Accepted relative violation.
    """
    return ExactCwc.from_arrays(points_world, normals_world, mu, reference_point).contains(wrench, tol)


def force_distribution(wrench, points_world, normals_world, mu, reference_point=None,
                       tol: float = MEMBERSHIP_TOLERANCE) -> np.ndarray | None:
    """Minimum-norm contact forces [N] (N, 3), world frame, producing ``wrench``
    within the friction cones, or None if none exists (arguments as
    ``exact_cwc_contains``)."""
    result = ExactCwc.from_arrays(points_world, normals_world, mu, reference_point).distribution(wrench, tol)
    return None if result is None else result.forces_world
