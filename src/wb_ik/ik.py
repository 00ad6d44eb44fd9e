"""Second-order whole-body IK on Pinocchio + ProxSuite (paper Sec. VI-A).

Each control step solves one dense QP over the generalised acceleration a:

    min_a  sum_i w_i || J_i a + drift_i - desired_i ||^2 + w_post || a_j - desired_j ||^2 + eps ||a||^2
    s.t.   J_c a + drift_c = -kd J_c v + kp e_c        every effector in contact
           l <= a_j <= u                                joint position and velocity limits

with tasks for the CoM, the angular momentum (centroidal momentum matrix),
the base orientation (level, facing the mean heading of the effectors'
targets), the swinging effectors and the posture. The
state is then integrated at constant acceleration over the step:
``q+ = q (+) (v + a dt / 2) dt``, ``v+ = v + a dt``.
"""

from __future__ import annotations

import time as _time
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from proxsuite import proxqp

from centroidal_lpg.contacts import ContactPatch, ContactSequence
from centroidal_lpg.robot import RobotModel
from centroidal_lpg.trajectory import CentroidalState, CentroidalTrajectory

from .exceptions import IkError
from .feasibility import UNBOUNDED, FeasibilityReport, JointLimits, feasibility_report
from .kinematics import (LOCAL_WORLD_ALIGNED, angular_momentum_task, com_task, frame_task, frame_wrench,
                         heading_yaw, level_error, placement_error, update_kinematics)
from .settings import IkSettings, SwingYield
from .swing import ContactInterval, ContactSchedule, SwingInterval, SwingTrajectory, swing_trajectory

ROOT_FRAME = "root_joint"
"""Frame of the free-flyer joint (the base)."""

_PROJECTION_DAMPING = 1e-4
"""Damping of the contact projection's least squares [m^2] (at 1e-8 a knee near
straight turned the correction into drifts of up to 45 mm)."""
_PROJECTION_TOLERANCE = 1e-6
"""Contact error [m, rad] below which the projection leaves the state alone."""


@dataclass(frozen=True)
class IkStep:
    """Outcome of one control step.

    Attributes:
        time: Time of ``q`` and ``v``, ``time_s + dt`` [s].
        q: Configuration at the end of the step, shape (nq,).
        v: Velocity at the end of the step, shape (nv,).
        a: Acceleration applied during the step, shape (nv,).
        ok: The QP was solved to tolerance.
        status: ProxQP status name.
        residuals: Norm of each task's residual ``J a + drift - desired``
            [m/s^2, rad/s^2, N m] by task name (``com``, ``angular_momentum``,
            ``trunk``, ``posture``, ``swing:<effector>``, ``contact:<effector>``).
        solve_time_s: Wall time of the step [s].
        torque_relaxed: No acceleration kept the joint torques within
            ``limits.effort_fraction`` of their limits (with the reference's
            forces): the step was solved without those rows.
    """

    time: float
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    ok: bool
    status: str
    residuals: dict[str, float]
    solve_time_s: float
    torque_relaxed: bool = False


def swing_share(rule: SwingYield, interval: SwingInterval, time_s: float, com_error: float) -> float:
    """Share of the swing weight left at ``time_s`` when the CoM is ``com_error`` [m] off (``SwingYield``)."""
    if rule.com_error <= 0 or com_error <= rule.com_error:
        return 1.0
    share = (rule.com_error / com_error) ** 2
    progress = (time_s - interval.t_start) / (interval.t_end - interval.t_start)
    landing = min(max((progress - rule.landing) / (1.0 - rule.landing), 0.0), 1.0)
    return share + (1.0 - share) * landing


@dataclass(frozen=True)
class IkResult:
    """A whole motion on a fixed time step.

    Attributes:
        times: Sample times [s], shape (N,).
        q: Configurations, shape (N, nq).
        v: Velocities, shape (N, nv).
        a: Accelerations applied from each sample to the next, shape (N, nv).
        com: CoM of each configuration [m], shape (N, 3).
        ok: Per step, the QP was solved, shape (N,).
        report: Whole-body feasibility of the plan.
    """

    times: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    com: np.ndarray
    ok: np.ndarray
    report: FeasibilityReport


@dataclass(frozen=True)
class _Effector:
    name: str
    frame_id: int
    dim: int  # 6 for planar soles (position and orientation), 3 for point contacts
    footprint: np.ndarray  # contact points in the effector frame [m], shape (P, 3)


def _interval_key(interval: ContactInterval | SwingInterval) -> tuple:
    """Hashable identity of an interval: effector, times and placements."""
    patches = (interval.patch,) if isinstance(interval, ContactInterval) else (interval.start, interval.end)
    placements = tuple(None if p is None else (tuple(np.round(p.position_world, 9)),
                                              tuple(np.round(np.asarray(p.rotation_world), 9).ravel()))
                       for p in patches)
    return (interval.effector, round(interval.t_start, 9), round(interval.t_end, 9), placements)


class WholeBodyIk:
    """Acceleration-level whole-body IK tracking a centroidal plan.

    Args:
        robot_model: From :func:`centroidal_lpg.robot.load_robot`.
        settings: Weights, gains and limits; default ``config/ik.yaml``.
    """

    def __init__(self, robot_model: RobotModel, settings: IkSettings | None = None) -> None:
        self.robot = robot_model
        self.settings = settings if settings is not None else IkSettings.from_yaml()
        self.model = robot_model.model
        self.data = self.model.createData()
        if self.model.joints[1].shortname() != "JointModelFreeFlyer":
            raise IkError("bad_input", "the model needs a free-flyer root joint")
        nv = self.model.nv
        self.limits = JointLimits.from_model(self.model, self.settings.robots.get(robot_model.config.name))
        self._effectors = [
            _Effector(name, robot_model.frame_ids[name], 6 if config.kind == "planar" else 3,
                      config.points_in_contact_frame)
            for name, config in robot_model.config.effectors.items()]
        self._root_frame = self.model.getFrameId(ROOT_FRAME)
        # The SRDF posture may sit on a limit (TALOS's grippers): move it inside the margins.
        self.q_posture = np.array(robot_model.q_reference, dtype=float)
        low, high = self.limits.inner_bounds(self.settings.limits.position_margin)
        limited = self.limits.q_index >= 0
        self.q_posture[self.limits.q_index[limited]] = np.clip(
            self.q_posture[self.limits.q_index[limited]], low[limited], high[limited])
        max_rows = 3 + 3 + 3 + sum(e.dim for e in self._effectors)
        self._cost_rows = np.zeros((max_rows, nv))
        self._cost_targets = np.zeros(max_rows)
        self._eq_rows = np.zeros((sum(e.dim for e in self._effectors), nv))
        self._eq_targets = np.zeros(len(self._eq_rows))
        n_joints = len(self.limits.v_index)
        # Joint torques within their effort limits: rows below the acceleration bounds, filled per step.
        self._torque_limited = np.flatnonzero(self.limits.effort > 0) if self.settings.limits.effort_fraction > 0 \
            else np.zeros(0, dtype=int)
        self._limit_rows = np.zeros((n_joints + len(self._torque_limited), nv))
        self._limit_rows[np.arange(n_joints), self.limits.v_index] = 1.0
        self._dynamics_data = self.model.createData()  # crba/nonLinearEffects, apart from the tasks' data
        self._diagonal = np.arange(nv) * (nv + 1)  # flat indices of the Hessian's diagonal
        self._qps: dict[int, proxqp.dense.QP] = {}
        self.q = self.q_posture.copy()
        self.v = np.zeros(nv)
        self._schedule: ContactSchedule | None = None
        self._keys: dict[int, tuple] = {}  # id of an interval of the schedule -> _interval_key
        # Touch-down placements and swings by interval content, so that a plan sent again (a new
        # but equal sequence object) keeps them and a changed plan does not reuse stale ones.
        self._anchors: dict[tuple, pin.SE3] = {}
        self._swings: dict[tuple, SwingTrajectory] = {}

    # ------------------------------------------------------------------ state
    def reset(self, q0: np.ndarray, v0: np.ndarray | None = None) -> None:
        """Start from (q0, v0) and forget every anchored contact and swing.

        Args:
            q0: Configuration, shape (nq,).
            v0: Velocity, shape (nv,); zero by default.
        """
        q0 = np.asarray(q0, dtype=float)
        if q0.shape != (self.model.nq,):
            raise IkError("bad_input", f"q0 has shape {q0.shape}, expected ({self.model.nq},)")
        self.q = q0.copy()
        self.v = np.zeros(self.model.nv) if v0 is None else np.asarray(v0, dtype=float).copy()
        self._anchors.clear()
        self._swings.clear()

    def schedule(self, sequence: ContactSequence) -> ContactSchedule:
        """Contact schedule of ``sequence`` (cached while it is the same object)."""
        if self._schedule is None or self._schedule.sequence is not sequence:
            self._schedule = ContactSchedule(sequence)
            self._keys = {id(item): _interval_key(item) for items in self._schedule.intervals.values()
                          for item in items}
        return self._schedule

    # --------------------------------------------------------------- one step
    def step(self, time_s: float, reference: CentroidalState, sequence: ContactSequence,
             dt: float) -> IkStep:
        """Solve one QP at ``time_s`` and integrate the state over ``dt``.

        Args:
            time_s: Time of the current state in the sequence [s].
            reference: Centroidal reference at ``time_s``.
            sequence: Contact sequence (which effectors hold, which swing).
            dt: Control period [s]; 0 computes the acceleration without
                integrating (the state stays at ``time_s``).

        Returns:
            The state at ``time_s + dt`` and the acceleration used at ``time_s``.
        """
        started = _time.perf_counter()
        settings = self.settings
        model, data, q, v = self.model, self.data, self.q, self.v
        schedule = self.schedule(sequence)
        update_kinematics(model, data, q, v)

        rows = self._cost_rows
        targets = self._cost_targets
        blocks: list[tuple[str, int, int, float]] = []  # name, first row, rows, sqrt(weight)
        count = 0

        def add_cost(name: str, weight: float, jacobian: np.ndarray, desired_minus_drift: np.ndarray) -> None:
            nonlocal count
            if weight <= 0:
                return
            size = len(desired_minus_drift)
            root = float(np.sqrt(weight))
            rows[count:count + size] = root * jacobian
            targets[count:count + size] = root * desired_minus_drift
            blocks.append((name, count, size, root))
            count += size

        gains = settings.com
        com = com_task(data, v)
        com_error = reference.com - data.com[0]
        desired = reference.com_acceleration + gains.kp * com_error + gains.kd * (reference.com_velocity - com.rate)
        add_cost("com", gains.weight, com.jacobian, desired - com.drift)
        com_lag = float(np.linalg.norm(com_error))

        gains = settings.angular_momentum
        if gains.weight > 0:  # skip the momentum matrix products when the task is off
            momentum = angular_momentum_task(data, v)
            desired = reference.angular_momentum_rate + gains.kd * (reference.angular_momentum - momentum.rate)
            add_cost("angular_momentum", gains.weight, momentum.jacobian, desired - momentum.drift)

        external = np.zeros(model.nv)  # sum J^T f of the reference's contact forces [N, N m]
        n_eq = 0
        eq_blocks: list[tuple[str, int, int]] = []
        held: list[tuple[_Effector, pin.SE3]] = []  # effectors in contact and their anchors
        target_rotations: list[np.ndarray] = []
        shape = settings.swing_shape
        gains = settings.swing
        for effector in self._effectors:
            interval = schedule.active(effector.name, time_s)
            if interval is None:
                continue
            placement = data.oMf[effector.frame_id]
            terms = frame_task(model, data, effector.frame_id)
            dim = effector.dim
            key = self._keys[id(interval)]
            if isinstance(interval, ContactInterval):
                anchor = self._anchors.get(key)
                if anchor is None:  # touch-down: hold the effector where it landed
                    anchor = self._anchors[key] = placement.copy()
                error = placement_error(anchor.translation, anchor.rotation, placement)
                held.append((effector, anchor))
                planned = reference.contact_forces.get(effector.name)
                if planned is not None and len(self._torque_limited):
                    wrench = frame_wrench(effector.footprint, placement.rotation,
                                          np.asarray(planned, dtype=float).reshape(-1, 3))
                    external += terms.jacobian[:dim].T @ wrench[:dim]
                contact = settings.contact
                self._eq_rows[n_eq:n_eq + dim] = terms.jacobian[:dim]
                self._eq_targets[n_eq:n_eq + dim] = (contact.kp * error - contact.kd * terms.rate
                                                     - terms.drift)[:dim]
                eq_blocks.append((f"contact:{effector.name}", n_eq, dim))
                n_eq += dim
                target_rotations.append(interval.patch.rotation_world)
                continue
            swing = self._swings.get(key)
            if swing is None:
                swing = self._swings[key] = swing_trajectory(interval, placement.homogeneous,
                                                             shape.clearance, shape.lift_fraction,
                                                             effector.footprint)
            sample = swing.sample(time_s)
            velocity = np.concatenate([sample.velocity, sample.angular_velocity])
            if dt > 0:
                # Feed-forward = mean reference acceleration over the step, so that the velocity
                # after it is exact: the landing law's jerk is too high for a zero-order hold.
                following = swing.sample(time_s + dt)
                feedforward = (np.concatenate([following.velocity, following.angular_velocity]) - velocity) / dt
            else:
                feedforward = np.concatenate([sample.acceleration, sample.angular_acceleration])
            error = placement_error(sample.position, sample.rotation, placement)
            desired = feedforward + gains.kp * error + gains.kd * (velocity - terms.rate)
            share = swing_share(settings.swing_yield, interval, time_s, com_lag)
            add_cost(f"swing:{effector.name}", share * gains.weight, terms.jacobian[:dim],
                     (desired - terms.drift)[:dim])
            target_rotations.append(sample.rotation)

        gains = settings.trunk
        if gains.weight > 0:  # base level, heading the way the effectors' targets face
            base = frame_task(model, data, self._root_frame)
            error = level_error(data.oMf[self._root_frame].rotation, heading_yaw(target_rotations))
            desired = gains.kp * error - gains.kd * base.rate[3:]
            add_cost("trunk", gains.weight, base.jacobian[3:], desired - base.drift[3:])

        active_rows = rows[:count]
        hessian = active_rows.T @ active_rows
        gradient = -(active_rows.T @ targets[:count])
        gains = settings.posture
        posture_desired = gains.kp * pin.difference(model, q, self.q_posture)[6:] - gains.kd * v[6:]
        diagonal = hessian.reshape(-1)  # a view: adds the regularisation and the posture in place
        diagonal[self._diagonal[:6]] += settings.qp.regularization
        diagonal[self._diagonal[6:]] += settings.qp.regularization + gains.weight
        gradient[6:] -= gains.weight * posture_desired

        # dt = 0 evaluates the step without moving; the bounds then use the horizon alone.
        lower, upper = self.limits.acceleration_bounds(q, v, dt if dt > 0 else settings.limits.horizon,
                                                       settings.limits)
        if len(self._torque_limited):
            lower, upper = self._torque_rows(q, v, external, lower, upper)
        a, status = self._solve(hessian, gradient, n_eq, lower, upper)
        torque_relaxed = False
        if status != proxqp.QPSolverOutput.PROXQP_SOLVED and len(self._torque_limited):
            # No motion keeps the torques in their limits with the reference's forces (or the
            # solver says so): track without them; the inverse dynamics then names the joint.
            n_joints = len(self.limits.v_index)
            lower[n_joints:], upper[n_joints:] = -UNBOUNDED, UNBOUNDED
            a, status = self._solve(hessian, gradient, n_eq, lower, upper)
            torque_relaxed = True
        ok = status == proxqp.QPSolverOutput.PROXQP_SOLVED and bool(np.all(np.isfinite(a)))
        if not np.all(np.isfinite(a)):
            a = -v / max(dt, settings.limits.horizon)  # brake rather than integrate garbage

        # Task residual norms, in the tasks' units (the cost rows are scaled by sqrt(weight)).
        squared = (rows[:count] @ a - targets[:count]) ** 2
        starts = [start for _, start, _, _ in blocks]
        residuals = {name: float(np.sqrt(value)) / root for (name, _, _, root), value
                     in zip(blocks, np.add.reduceat(squared, starts))} if blocks else {}
        residuals["posture"] = float(np.linalg.norm(a[6:] - posture_desired))
        if eq_blocks:
            squared = (self._eq_rows[:n_eq] @ a - self._eq_targets[:n_eq]) ** 2
            for (name, _, _), value in zip(eq_blocks, np.add.reduceat(squared, [b[1] for b in eq_blocks])):
                residuals[name] = float(np.sqrt(value))

        if dt > 0:
            self.q = pin.integrate(model, q, (v + 0.5 * dt * a) * dt)
            self.v = v + dt * a
            if held:
                self._project_contacts(held)
        return IkStep(time_s + max(dt, 0.0), self.q, self.v, a, ok, status.name, residuals,
                      _time.perf_counter() - started, torque_relaxed)

    def _torque_rows(self, q: np.ndarray, v: np.ndarray, external: np.ndarray, lower: np.ndarray,
                     upper: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Fill the torque rows of the inequalities: ``tau = M_j a + h_j - (J^T f_ref)_j``
        within ``effort_fraction`` of the effort limits; returns the bounds of
        every inequality row (the acceleration bounds, then the torque bounds)."""
        model, data = self.model, self._dynamics_data
        pin.crba(model, data, q)
        mass_matrix = np.triu(data.M) + np.triu(data.M, 1).T  # crba fills the upper triangle only
        rows = self.limits.v_index[self._torque_limited]
        self._limit_rows[len(self.limits.v_index):] = mass_matrix[rows]
        bias = pin.nonLinearEffects(model, data, q, v)[rows] - external[rows]
        effort = self.settings.limits.effort_fraction * self.limits.effort[self._torque_limited]
        return np.concatenate([lower, -effort - bias]), np.concatenate([upper, effort - bias])

    def _project_contacts(self, held: list[tuple[_Effector, pin.SE3]]) -> None:
        """Post-stabilisation of the contacts (Ascher et al. 1995): move the
        integrated configuration back onto the anchored placements by a
        minimum-norm correction of all coordinates, the free flyer included;
        the velocities are not projected (doing so pushed joints past their
        velocity limits).

        The QP meets the contact constraints exactly, but at the acceleration
        level: a step at constant acceleration moves the effector by the
        second-order prediction plus O(dt^3) terms, ~0.2 mm per 10 ms step when
        joints move at their velocity limits, more than Baumgarte's feedback
        removes before it adds up. Minimum-norm corrections (the corrections
        are of that size) remove it at every step. The base takes its share:
        with the base left as integrated, legs near their straight-knee
        singularity undid the knees' integrated motion at every step, so the
        knees kept a velocity (-0.06 rad/s) that moved nothing.
        """
        iterations = self.settings.contact.projection_iterations
        if iterations < 1:
            return
        model, data = self.model, self.data
        rows = sum(effector.dim for effector, _ in held)
        jacobian = np.empty((rows, model.nv))
        error = np.empty(rows)
        for _ in range(iterations):
            pin.framesForwardKinematics(model, data, self.q)
            row = 0
            for effector, anchor in held:
                dim = effector.dim
                error[row:row + dim] = placement_error(anchor.translation, anchor.rotation,
                                                       data.oMf[effector.frame_id])[:dim]
                row += dim
            if np.abs(error).max() < _PROJECTION_TOLERANCE:
                break  # within tolerance (most steps): no Jacobian, no solve
            pin.computeJointJacobians(model, data, self.q)
            row = 0
            for effector, _ in held:
                jacobian[row:row + effector.dim] = pin.getFrameJacobian(model, data, effector.frame_id,
                                                                        LOCAL_WORLD_ALIGNED)[:effector.dim]
                row += effector.dim
            # damped: the error a straight leg cannot remove stays rather than blowing up
            gram = jacobian @ jacobian.T + _PROJECTION_DAMPING * np.eye(rows)
            self.q = pin.integrate(model, self.q, jacobian.T @ np.linalg.solve(gram, error))
        limited = self.limits.q_index >= 0
        index = self.limits.q_index[limited]
        self.q[index] = np.clip(self.q[index], self.limits.lower[limited], self.limits.upper[limited])

    def _solve(self, hessian: np.ndarray, gradient: np.ndarray, n_eq: int,
               lower: np.ndarray, upper: np.ndarray) -> tuple[np.ndarray, proxqp.QPSolverOutput]:
        """Solve with the preallocated QP of this number of equalities,
        warm-started from its previous solution."""
        qp = self._qps.get(n_eq)
        eq_rows = self._eq_rows[:n_eq] if n_eq else None
        eq_targets = self._eq_targets[:n_eq] if n_eq else None
        if qp is None:
            qp = proxqp.dense.QP(self.model.nv, n_eq, len(lower))
            qp.settings.eps_abs = self.settings.qp.eps_abs
            qp.settings.eps_rel = 0.0
            qp.settings.max_iter = self.settings.qp.max_iter
            # the inner iterations too: ProxQP's default allows 1500 per outer one, so a step the
            # torque rows make infeasible took 0.5 s to be found so
            qp.settings.max_iter_in = self.settings.qp.max_iter
            qp.settings.verbose = False
            qp.init(hessian, gradient, eq_rows, eq_targets, self._limit_rows, lower, upper)
            qp.solve()
            # ProxSuite 0.8 crashes when warm-starting a QP that never ran, so switch after the first solve.
            qp.settings.initial_guess = proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
            self._qps[n_eq] = qp
        else:
            # C changes only through the torque rows (the mass matrix of the new q)
            qp.update(H=hessian, g=gradient, A=eq_rows, b=eq_targets,
                      C=self._limit_rows if len(self._torque_limited) else None, l=lower, u=upper)
            qp.solve()
            if qp.results.info.status != proxqp.QPSolverOutput.PROXQP_SOLVED:
                # after a jump of the reference (a restarted lpg) or a solve the torque rows made
                # infeasible, the previous solution is a poor start
                qp.settings.initial_guess = proxqp.InitialGuess.EQUALITY_CONSTRAINED_INITIAL_GUESS
                qp.solve()
                qp.settings.initial_guess = proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
        return qp.results.x.copy(), qp.results.info.status

    # ------------------------------------------------------- initial posture
    def initial_configuration(self, sequence: ContactSequence, com_world: np.ndarray | None = None,
                              time_s: float = 0.0) -> np.ndarray:
        """Reference posture with the contacts of the phase at ``time_s`` in place.

        A Levenberg-Marquardt IK (one small QP per iteration, joint limits as
        bounds): the phase's contacts are equality constraints, the CoM
        is pulled to ``com_world``, the base kept level facing the contacts'
        mean heading, and the joints near
        the reference posture.

        Args:
            sequence: The contact sequence.
            com_world: CoM to reach [m], shape (3,); default above the
                centroid of the contacts, at the reference posture's
                height above its own contact effectors.
            time_s: Time in the sequence [s]; its phase gives the contacts.

        Returns:
            Configuration, shape (nq,).

        Raises:
            IkError: The contacts or the CoM cannot be reached.
        """
        settings = self.settings.initial_configuration
        model, data = self.model, self.data
        phase = sequence.phase_at(time_s)
        effectors = {e.name: e for e in self._effectors}
        contacts = [(effectors[patch.effector], patch) for patch in phase.contacts]
        yaw = heading_yaw([np.asarray(patch.rotation_world) for _, patch in contacts])
        q = self._placed_reference(contacts, yaw)
        if com_world is None:
            com_world = self._default_com(contacts)
        com_target = np.asarray(com_world, dtype=float)
        nv = model.nv
        n_eq = sum(effector.dim for effector, _ in contacts)
        limited = self.limits.q_index >= 0
        low, high = self.limits.inner_bounds(self.settings.limits.position_margin)
        qp = proxqp.dense.QP(nv, n_eq, len(self.limits.v_index))
        qp.settings.eps_abs = 1e-10
        qp.settings.eps_rel = 0.0
        qp.settings.max_iter = self.settings.qp.max_iter
        qp.settings.verbose = False
        contact_error = com_error = np.inf
        for _ in range(settings.max_iterations):
            pin.computeJointJacobians(model, data, q)
            pin.updateFramePlacements(model, data)
            com = pin.centerOfMass(model, data, q, False)
            jacobian_com = pin.jacobianCenterOfMass(model, data, q, False)
            eq_rows = np.zeros((n_eq, nv))
            eq_targets = np.zeros(n_eq)
            row = 0
            for effector, patch in contacts:
                error = placement_error(patch.position_world, np.asarray(patch.rotation_world),
                                        data.oMf[effector.frame_id])[:effector.dim]
                eq_rows[row:row + effector.dim] = pin.getFrameJacobian(
                    model, data, effector.frame_id, LOCAL_WORLD_ALIGNED)[:effector.dim]
                eq_targets[row:row + effector.dim] = error
                row += effector.dim
            contact_error = float(np.abs(eq_targets).max()) if n_eq else 0.0
            com_error = float(np.linalg.norm(com_target - com))
            base_jacobian = pin.getFrameJacobian(model, data, self._root_frame, LOCAL_WORLD_ALIGNED)[3:]
            level = level_error(data.oMf[self._root_frame].rotation, yaw)
            posture = pin.difference(model, q, self.q_posture)
            hessian = np.zeros((nv, nv))
            gradient = np.zeros(nv)
            cost = 0.0
            for gains, rows, target in ((self.settings.com, jacobian_com, com_target - com),
                                        (self.settings.trunk, base_jacobian, level)):
                hessian += gains.weight * gains.kp * rows.T @ rows
                gradient -= gains.weight * gains.kp * rows.T @ target
                cost += gains.weight * gains.kp * float(target @ target)
            posture_weight = self.settings.posture.weight * self.settings.posture.kp
            hessian[6:, 6:] += posture_weight * np.eye(nv - 6)
            gradient[6:] -= posture_weight * posture[6:]
            cost += posture_weight * float(posture[6:] @ posture[6:])
            # Levenberg-Marquardt damping grows with the cost (Sugihara 2011): short steps far
            # from the target keep the contact linearisation valid, full Gauss-Newton near it.
            hessian += (settings.damping + cost) * np.eye(nv)
            positions = self.limits.positions(q)
            lower = np.where(limited, low - positions, -UNBOUNDED)
            upper = np.where(limited, high - positions, UNBOUNDED)
            qp.init(hessian, gradient, eq_rows if n_eq else None, eq_targets if n_eq else None,
                    self._limit_rows[:len(self.limits.v_index)], lower, upper)
            qp.solve()
            step = qp.results.x
            if qp.results.info.status == proxqp.QPSolverOutput.PROXQP_PRIMAL_INFEASIBLE \
                    or not np.all(np.isfinite(step)):
                break  # the contacts cannot be met within the joint limits from here
            if contact_error < settings.contact_tolerance and np.abs(step).max() < settings.step_tolerance:
                break  # converged (to the target, or as close as the contacts and limits allow)
            q = pin.integrate(model, q, step)
        if contact_error >= settings.contact_tolerance:
            raise IkError("unreachable_contact",
                          f"contacts missed by {contact_error:.2e} m or rad within the "
                          f"joint limits", contact_error)
        if com_error >= settings.com_tolerance:
            raise IkError("unreachable_com", f"CoM target {com_target.round(4).tolist()} missed by "
                          f"{com_error * 1e3:.2f} mm with the contacts held", com_error)
        return q

    def _placed_reference(self, contacts: list[tuple[_Effector, ContactPatch]], yaw: float) -> np.ndarray:
        """Reference posture turned by ``yaw`` [rad] and moved so that its
        contact effectors' centroid matches the patches'."""
        q = self.q_posture.copy()
        robot_points = self._positions(q, [e for e, _ in contacts])
        patch_points = np.array([patch.position_world for _, patch in contacts])
        rotation = pin.utils.rpyToMatrix(0.0, 0.0, yaw)
        base = pin.XYZQUATToSE3(q[:7])
        centroid_robot = robot_points.mean(axis=0)
        new_base = pin.SE3(rotation @ base.rotation,
                           rotation @ (base.translation - centroid_robot) + patch_points.mean(axis=0))
        q[:7] = pin.SE3ToXYZQUAT(new_base)
        return q

    def _positions(self, q: np.ndarray, effectors: list[_Effector]) -> np.ndarray:
        """Effector frame origins [m], shape (E, 3), with this IK's own Data (the
        robot's is shared by every user of the cached RobotModel)."""
        pin.framesForwardKinematics(self.model, self.data, q)
        return np.array([self.data.oMf[e.frame_id].translation for e in effectors])

    def _default_com(self, contacts: list[tuple[_Effector, ContactPatch]]) -> np.ndarray:
        """Above the centroid of the contacts, at the reference posture's
        CoM height above the same effectors."""
        q = self.q_posture
        reference_height = pin.centerOfMass(self.model, self.data, q)[2] \
            - self._positions(q, [e for e, _ in contacts])[:, 2].mean()
        centroid = np.mean([patch.position_world for _, patch in contacts], axis=0)
        return centroid + np.array([0.0, 0.0, reference_height])

    # ---------------------------------------------------------- whole motion
    def track(self, sequence: ContactSequence, trajectory: CentroidalTrajectory, dt: float = 0.005,
              progress: bool = False) -> IkResult:
        """Track a whole centroidal trajectory from its first knot to its last.

        Starts at rest from :meth:`initial_configuration` with the
        contacts and the CoM of the trajectory's first knot, then calls
        :meth:`step` every ``dt``.

        Args:
            sequence: Contact sequence the trajectory was planned for.
            trajectory: Centroidal reference (absolute sequence times).
            dt: Control period [s].
            progress: Show a progress bar.

        Returns:
            The motion and its feasibility report.
        """
        if dt <= 0:
            raise IkError("bad_input", f"dt must be > 0, got {dt}")
        q0 = self.initial_configuration(sequence, trajectory.com[0], float(trajectory.times[0]))
        self.reset(q0)
        count = int(np.floor(trajectory.duration / dt + 1e-9)) + 1
        times = trajectory.times[0] + dt * np.arange(count)
        q = np.zeros((count, self.model.nq))
        v = np.zeros((count, self.model.nv))
        a = np.zeros((count, self.model.nv))
        ok = np.zeros(count, dtype=bool)
        samples = range(count)
        if progress:
            from tqdm import tqdm

            samples = tqdm(samples, desc="ik", unit="step")
        for k in samples:
            q[k], v[k] = self.q, self.v
            result = self.step(float(times[k]), trajectory.state_at(float(times[k])), sequence, dt)
            a[k], ok[k] = result.a, result.ok
        report, com = feasibility_report(self.robot, self.limits, self.settings.feasibility,
                                         self.schedule(sequence), trajectory, times, q, v, a, ok)
        return IkResult(times, q, v, a, com, ok, report)
