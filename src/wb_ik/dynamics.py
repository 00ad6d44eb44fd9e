"""Inverse dynamics of the IK's motion: contact forces and joint torques that
satisfy the whole-body equations of motion for its (q, v, a).

The IK is kinematic: its acceleration says nothing of forces, and the plan's
forces do not balance the whole body's motion (the plan's model is
centroidal). Per step, with ``b = RNEA(q, v, a) = M a + h`` and ``J`` the
world-frame Jacobians of the contact points (three rows each), one small
dense ProxQP over the point forces f [N] (world frame):

    min_{f, s}  ||f - f_planned||^2 + r ||f||^2 + W ||s||^2          [N^2]
    s.t.   J_base^T f + s_base = b_base          the 6 base rows: no force on the free flyer
           -e <= b_joints - J_joints^T f - s_tau <= e    URDF effort limits (config/ik.yaml overrides)
           f.n >= 0 and f in the pyramid inscribed in the point's friction cone (the plan's mu)

and ``tau = b_joints - J_joints^T f`` (torque rows only for the joints a
contact force moves; the others' torque is b_joints whatever f). The slacks
s keep the QP feasible. With W = ``slack_weight`` = 1e4, a step that has
exact forces ends with slacks ~ |f - f_planned| / W (~ 0.01 N): all slacks
below ``tolerance`` (0.05 N, N m) make it feasible, and the least-norm force
change that removes the base-row slack makes the base rows hold to
round-off (the cones and torque limits then hold within ``tolerance``). A
hard QP without slacks, an exact L1 penalty, or W >= 1e6 made ProxQP 0.8 run
10^3-10^5 iterations (up to seconds) on infeasible or barely infeasible
steps; this form takes 2-20. Otherwise the step is infeasible and the
result names the limit that binds: a torque over its limit, else the inequality with the largest multiplier (a friction
cone, a contact that would have to pull, a torque at its limit), else the
base rows themselves (no contact can give that wrench, e.g. in flight).
"""

from __future__ import annotations

import time as _time
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from proxsuite import proxqp

from centroidal_lpg.robot import RobotModel
from centroidal_lpg.trajectory import GRAVITY, CentroidalState

from .exceptions import IkError
from .feasibility import JointLimits
from .kinematics import LOCAL_WORLD_ALIGNED
from .settings import DynamicsSettings
from .swing import ContactInterval, ContactSchedule

_ACTIVE_MULTIPLIER = 1e-6
"""Smallest multiplier of an inequality that counts as binding [N] (unit-norm rows, cost in N^2)."""


@dataclass(frozen=True)
class ContactLoad:
    """An effector in contact and the forces the plan gives it.

    Attributes:
        effector: Effector name.
        rotation: Contact frame in the world (its z axis is the normal), shape (3, 3).
        friction: Coulomb friction coefficient [-].
        planned: Planned point forces, world frame [N], shape (P, 3).
    """

    effector: str
    rotation: np.ndarray
    friction: float
    planned: np.ndarray


def contact_loads(robot: RobotModel, schedule: ContactSchedule, time_s: float,
                  reference: CentroidalState) -> list[ContactLoad]:
    """The effectors the IK holds at ``time_s`` (contact intervals of ``schedule``),
    with their patches' frames and friction and the reference's forces (zero
    where the reference has none)."""
    loads = []
    for name, config in robot.config.effectors.items():
        interval = schedule.active(name, time_s)
        if not isinstance(interval, ContactInterval):
            continue
        points = len(config.points_in_contact_frame)
        planned = reference.contact_forces.get(name)
        planned = np.zeros((points, 3)) if planned is None else np.asarray(planned, dtype=float).reshape(points, 3)
        patch = interval.patch
        loads.append(ContactLoad(name, np.asarray(patch.rotation_world, dtype=float),
                                 float(patch.friction_coefficient), planned))
    return loads


@dataclass(frozen=True)
class BindingLimit:
    """The limit that makes a step infeasible.

    Attributes:
        kind: ``torque`` (a joint over or at its effort limit), ``friction``
            (a contact's force on its cone), ``unilateral`` (a contact that
            would have to pull) or ``base_rows`` (no contact force gives the
            base's wrench, e.g. in flight).
        name: The joint or the effector; empty for ``base_rows``.
    """

    kind: str
    name: str

    def __str__(self) -> str:
        return {"torque": f"effort limit of {self.name}", "friction": f"friction cone at {self.name}",
                "unilateral": f"unilateral contact at {self.name}"}.get(self.kind, "base rows (no contact wrench)")


@dataclass(frozen=True)
class DynamicsResult:
    """Forces and torques of one step.

    Attributes:
        feasible: Every constraint met within ``tolerance``.
        tau: Actuated joint torques, ``JointLimits`` order [N m], shape (nj,);
            over the limit when the torque limit binds (what the motion needs).
        forces: Point forces per effector in contact, world frame [N], shape (P, 3).
        base_residual: ``b_base - J_base^T f``: the wrench the free flyer
            would still need, in the base frame [N, N m], shape (6,).
        torque_ratio: Largest |tau| / effort limit [-].
        worst_joint: Joint of ``torque_ratio``.
        binding: Why the step is infeasible; None when feasible.
        status: ProxQP status of the last QP solved.
        solve_time_s: Wall time of the build and the solve(s) [s].
    """

    feasible: bool
    tau: np.ndarray
    forces: dict[str, np.ndarray]
    base_residual: np.ndarray
    torque_ratio: float
    worst_joint: str
    binding: BindingLimit | None
    status: str
    solve_time_s: float

    @property
    def message(self) -> str:
        """One line: feasible with the torque margin, or the binding limit and the residual."""
        residual = (f"base rows miss by {np.linalg.norm(self.base_residual[:3]):.1f} N, "
                    f"{np.linalg.norm(self.base_residual[3:]):.1f} N m")
        if self.binding is None:
            return f"dynamics feasible: torque ratio {self.torque_ratio:.2f} ({self.worst_joint})"
        return (f"no dynamically feasible forces: {self.binding} binds (torque ratio "
                f"{self.torque_ratio:.2f} at {self.worst_joint}); {residual}")


@dataclass(frozen=True)
class DynamicsProblem:
    """The QP of one step, built and not solved, in ProxQP's dense form over
    ``x = [f; slacks]``: min x^T H x / 2 + g^T x s.t. A x = b, l <= C x <= u.

    Attributes:
        hessian: H, shape (n, n).
        gradient: g, shape (n,).
        equality_matrix: A (the base rows), shape (6, n).
        equality_vector: b [N, N m], shape (6,).
        inequality_matrix: C, unit-norm rows (so that multipliers compare), shape (m, n).
        lower: l, shape (m,).
        upper: u, shape (m,).
        labels: The limit of each inequality row, shape (m,).
        row_points: Contact point (index into f / 3) of each inequality row, -1 for torque rows, shape (m,).
        generalized_forces: ``RNEA(q, v, a)`` [N, N m], shape (nv,).
        point_jacobian: World-frame Jacobians of the contact points, stacked, shape (3 P, nv).
        loads: The contacts, in the order of the forces in x (a slack per
            base row, then one per torque row, follow them).
    """

    hessian: np.ndarray
    gradient: np.ndarray
    equality_matrix: np.ndarray
    equality_vector: np.ndarray
    inequality_matrix: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    labels: tuple[BindingLimit, ...]
    row_points: np.ndarray
    generalized_forces: np.ndarray
    point_jacobian: np.ndarray
    loads: tuple[ContactLoad, ...]


class InverseDynamics:
    """Contact forces and joint torques for the IK's motion.

    Args:
        robot: The robot (its model; this object keeps its own Data).
        limits: Its joint limits (effort limits with the config's overrides).
        settings: QP settings; ``IkSettings.dynamics`` by default.
    """

    def __init__(self, robot: RobotModel, limits: JointLimits, settings: DynamicsSettings | None = None) -> None:
        self.robot = robot
        self.model = robot.model
        self.data = self.model.createData()
        self.limits = limits
        self.settings = settings if settings is not None else DynamicsSettings()
        self._limited = np.isfinite(limits.effort) & (limits.effort > 0)  # a 0 effort limit: none in the URDF
        self._weight = robot.mass * abs(GRAVITY[2])  # m g [N]
        self._qps: dict[tuple[int, int], proxqp.dense.QP] = {}

    # ---------------------------------------------------------------- build
    def build(self, q: np.ndarray, v: np.ndarray, a: np.ndarray, loads: list[ContactLoad]) -> DynamicsProblem:
        """The QP for the state (q, v), acceleration a and contacts ``loads``.

        Raises:
            IkError: A load names an unknown effector or has the wrong number of points.
        """
        model, data, limits, settings = self.model, self.data, self.limits, self.settings
        b = pin.rnea(model, data, q, v, a).copy()
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        n_f = 3 * sum(len(load.planned) for load in loads)
        jacobian = np.zeros((n_f, model.nv))
        row = 0
        for load in loads:
            config = self.robot.config.effectors.get(load.effector)
            if config is None or len(config.points_in_contact_frame) != len(load.planned):
                raise IkError("bad_input", f"contact {load.effector!r}: unknown effector or "
                              f"{len(load.planned)} planned point forces")
            frame = self.robot.frame_ids[load.effector]
            placement = data.oMf[frame]
            frame_jacobian = pin.getFrameJacobian(model, data, frame, LOCAL_WORLD_ALIGNED)
            for point in config.points_in_contact_frame:
                # a point's linear velocity: origin's plus omega x offset
                offset = placement.rotation @ point
                jacobian[row:row + 3] = frame_jacobian[:3] - pin.skew(offset) @ frame_jacobian[3:]
                row += 3
        joints = limits.v_index
        joint_jacobian_t = jacobian[:, joints].T  # (nj, n_f): torque = b_j - this @ f
        # a torque no contact force moves is what it is: checked in the result, not a QP row
        torque_rows = np.flatnonzero(self._limited & (np.abs(joint_jacobian_t).sum(axis=1) > 0))
        k = len(torque_rows)
        n = n_f + 6 + k  # forces, then a slack per base row and per torque row

        # The cost is in N^2 (per (m g)^2 ProxQP 0.8 reported feasible problems primal infeasible).
        hessian = np.zeros((n, n))
        gradient = np.zeros(n)
        planned = np.concatenate([load.planned.reshape(-1) for load in loads]) if loads else np.zeros(0)
        forces = np.arange(n_f)
        hessian[forces, forces] = 2.0 * (1.0 + settings.force_regularization)
        gradient[:n_f] = -2.0 * planned
        slacks = np.arange(n_f, n)
        hessian[slacks, slacks] = 2.0 * settings.slack_weight

        equality = np.zeros((6, n))
        equality[:, :n_f] = jacobian[:, :6].T
        equality[:, n_f:n_f + 6] = np.eye(6)

        facets = settings.friction_facets
        n_points = n_f // 3
        m = k + (facets + 1) * n_points
        inequality = np.zeros((m, n))
        lower = np.full(m, -1e20)
        upper = np.zeros(m)
        labels: list[BindingLimit] = []
        effort = limits.effort[torque_rows]
        inequality[:k, :n_f] = -joint_jacobian_t[torque_rows]
        inequality[np.arange(k), n_f + 6 + np.arange(k)] = -1.0  # tau - slack within the limit
        lower[:k] = -effort - b[joints[torque_rows]]
        upper[:k] = effort - b[joints[torque_rows]]
        labels += [BindingLimit("torque", limits.names[j]) for j in torque_rows]
        row_points = np.full(m, -1)
        row, r = 0, k
        for load in loads:
            cone = self._cone_rows(load)
            for _ in load.planned:
                row_points[r:r + facets + 1] = row // 3
                inequality[r:r + facets + 1, row:row + 3] = cone
                labels += [BindingLimit("friction", load.effector)] * facets \
                    + [BindingLimit("unilateral", load.effector)]
                r += facets + 1
                row += 3
        norms = np.linalg.norm(inequality, axis=1)
        inequality /= norms[:, None]
        lower /= norms
        upper /= norms
        return DynamicsProblem(hessian, gradient, equality, b[:6].copy(), inequality, lower, upper,
                               tuple(labels), row_points, b, jacobian, tuple(loads))

    # ---------------------------------------------------------------- solve
    def solve_problem(self, problem: DynamicsProblem) -> tuple[np.ndarray, np.ndarray, str]:
        """Solve with the preallocated QP of these dimensions, warm-started
        from its previous solution.

        Returns:
            x, the inequality multipliers (shape (m,)) and the ProxQP status name.
        """
        n, m = len(problem.gradient), len(problem.lower)
        key = (n, m)
        qp = self._qps.get(key)
        arguments = (problem.hessian, problem.gradient, problem.equality_matrix, problem.equality_vector,
                     problem.inequality_matrix, problem.lower, problem.upper)
        if qp is None:
            qp = proxqp.dense.QP(n, 6, m)
            qp.settings.eps_abs = self.settings.eps_abs
            qp.settings.eps_rel = self.settings.eps_rel
            qp.settings.max_iter = self.settings.max_iter
            # bounds the inner iterations too (ProxQP's default allows 1500 per outer one)
            qp.settings.max_iter_in = self.settings.max_iter
            qp.settings.verbose = False
            qp.init(*arguments)
            qp.solve()
            # ProxSuite 0.8 crashes when warm-starting a QP that never ran: switch after the first solve
            qp.settings.initial_guess = proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
            self._qps[key] = qp
        else:
            qp.update(*arguments)
            qp.solve()
            if qp.results.info.status != proxqp.QPSolverOutput.PROXQP_SOLVED:
                # The slack form is always feasible (f = 0 meets every cone): a warm start that
                # ends "primal infeasible" is a poor start (seen after touch-downs); start over.
                qp.settings.initial_guess = proxqp.InitialGuess.EQUALITY_CONSTRAINED_INITIAL_GUESS
                qp.solve()
                qp.settings.initial_guess = proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
        return qp.results.x.copy(), qp.results.z.copy(), qp.results.info.status.name

    def solve(self, q: np.ndarray, v: np.ndarray, a: np.ndarray, loads: list[ContactLoad]) -> DynamicsResult:
        """Forces and torques for (q, v, a) with the contacts ``loads``.

        Args:
            q: Configuration, shape (nq,).
            v: Velocity, shape (nv,).
            a: Acceleration, shape (nv,).
            loads: Effectors in contact (:func:`contact_loads`).
        """
        started = _time.perf_counter()
        problem = self.build(q, v, a, loads)
        x, multipliers, status = self.solve_problem(problem)
        return self._result(problem, x, multipliers, status, started)

    def _result(self, problem: DynamicsProblem, x: np.ndarray, multipliers: np.ndarray, status: str,
                started: float) -> DynamicsResult:
        """Torques, residuals and the binding limit of a solution, computed from f alone."""
        tolerance = self.settings.tolerance
        limits = self.limits
        n_f = len(problem.point_jacobian)
        f = x[:n_f].copy()
        b = problem.generalized_forces
        base_rows = problem.point_jacobian[:, :6].T
        slack = x[n_f:n_f + 6]
        if n_f and float(np.abs(x[n_f:]).max()) <= tolerance:
            # A slack this small is the weight's price, not a violation: the least-norm
            # force change that removes it meets the base rows to round-off. It is weighted by
            # each point's load so that an unloaded corner stays unloaded (not pulled).
            normals = np.concatenate([np.tile(load.rotation[:, 2], (len(load.planned), 1)) for load in problem.loads])
            load_share = np.repeat(np.maximum(np.einsum("pi,pi->p", f.reshape(-1, 3), normals), 0.0), 3)
            weights = load_share if load_share.sum() > 0 else np.ones(n_f)
            weighted = base_rows * weights
            f += weights * (base_rows.T @ np.linalg.lstsq(weighted @ base_rows.T, slack, rcond=None)[0])
        joint_forces = problem.point_jacobian.T @ f
        tau = b[limits.v_index] - joint_forces[limits.v_index]
        residual = b[:6] - joint_forces[:6]
        effort = np.where(self._limited, limits.effort, np.inf)
        ratios = np.abs(tau) / effort
        worst = int(np.argmax(ratios))
        excess = float(np.max(np.abs(tau) - effort))
        forces = self._by_effector(problem.loads, f)
        cone_violation = max((float(np.max(self._cone_rows(load) @ forces[load.effector].T)) for load in problem.loads),
                             default=0.0)
        # Judged on the forces themselves: an iteration cap that stops at forces meeting every
        # constraint is not an infeasible step (ProxQP hit it on soles with an unloaded corner).
        feasible = (bool(np.all(np.isfinite(f))) and float(np.abs(residual).max()) <= tolerance
                    and excess <= tolerance and cone_violation <= tolerance)
        binding = None
        if not feasible:
            active = np.abs(multipliers[:len(problem.labels)])
            if excess > tolerance:
                binding = BindingLimit("torque", limits.names[worst])
            elif len(active) and active.max() > _ACTIVE_MULTIPLIER:
                row = int(np.argmax(active))
                binding = problem.labels[row]
                point = problem.row_points[row]
                if binding.kind == "friction" and float(next(
                        load.rotation[:, 2] for load in problem.loads if load.effector == binding.name)
                        @ f[3 * point:3 * point + 3]) <= tolerance:
                    # every facet of an unloaded point is active: the contact would have to pull there
                    binding = BindingLimit("unilateral", binding.name)
            else:
                binding = BindingLimit("base_rows", "")
        return DynamicsResult(feasible, tau, forces, residual, float(ratios[worst]), limits.names[worst],
                              binding, status, _time.perf_counter() - started)

    def _cone_rows(self, load: ContactLoad) -> np.ndarray:
        """Unnormalised cone rows of a contact (``row @ f <= 0``), shape (N + 1, 3)."""
        facets = self.settings.friction_facets
        angles = 2.0 * np.pi * np.arange(facets) / facets
        directions = np.cos(angles)[:, None] * load.rotation[:, 0] + np.sin(angles)[:, None] * load.rotation[:, 1]
        return np.vstack([directions - load.friction * np.cos(np.pi / facets) * load.rotation[:, 2],
                          -load.rotation[:, 2]])

    @staticmethod
    def _by_effector(loads: tuple[ContactLoad, ...], f: np.ndarray) -> dict[str, np.ndarray]:
        forces, offset = {}, 0
        for load in loads:
            count = len(load.planned)
            forces[load.effector] = f[offset:offset + 3 * count].reshape(count, 3).copy()
            offset += 3 * count
        return forces
