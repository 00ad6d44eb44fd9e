"""Joint limits as acceleration bounds, and the whole-body feasibility report
of a centroidal plan (IK success, CoM tracking, contact drift, joint-limit
margins, joint torques with the planned contact forces)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from centroidal_lpg.robot import RobotModel
from centroidal_lpg.trajectory import CentroidalTrajectory

from .kinematics import LOCAL_WORLD_ALIGNED, frame_wrench
from .settings import FeasibilityThresholds, LimitSettings, RobotLimitOverride
from .swing import ContactInterval, ContactSchedule

UNBOUNDED = 1e20
"""What ProxQP is given for a missing bound."""


@dataclass(frozen=True)
class JointLimits:
    """URDF limits of the actuated joints (with the config's overrides).

    Attributes:
        v_index: Velocity indices of the actuated joints, shape (n,).
        q_index: Their configuration indices (-1 for joints without
            position limits, e.g. continuous ones), shape (n,).
        lower: Position lower limits [rad] (-inf when none), shape (n,).
        upper: Position upper limits [rad] (+inf when none), shape (n,).
        velocity: Velocity limits [rad/s], shape (n,).
        effort: Effort limits [N m], shape (n,).
        names: Joint names, one per index.
    """

    v_index: np.ndarray
    q_index: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray
    names: tuple[str, ...]

    @classmethod
    def from_model(cls, model: pin.Model, override: RobotLimitOverride | None = None) -> "JointLimits":
        """Limits of every joint after the free flyer."""
        v_index, q_index, lower, upper, names = [], [], [], [], []
        for joint_id in range(2, model.njoints):
            joint = model.joints[joint_id]
            for k in range(joint.nv):
                v_index.append(joint.idx_v + k)
                names.append(model.names[joint_id])
                if joint.nq == joint.nv:
                    q_index.append(joint.idx_q + k)
                    lower.append(model.lowerPositionLimit[joint.idx_q + k])
                    upper.append(model.upperPositionLimit[joint.idx_q + k])
                else:
                    q_index.append(-1)
                    lower.append(-np.inf)
                    upper.append(np.inf)
        v_index_array = np.array(v_index, dtype=int)
        velocity = np.array(model.velocityLimit[v_index_array], dtype=float)
        effort = np.array(model.effortLimit[v_index_array], dtype=float)
        if override is not None and override.velocity_limit is not None:
            velocity[:] = override.velocity_limit
        if override is not None and override.effort_limit is not None:
            effort[:] = override.effort_limit
        return cls(v_index_array, np.array(q_index, dtype=int), np.array(lower), np.array(upper),
                   velocity, effort, tuple(names))

    def positions(self, q: np.ndarray) -> np.ndarray:
        """Joint positions of the limited joints (nan where unlimited), shape (..., n)."""
        q = np.asarray(q)
        values = q[..., np.maximum(self.q_index, 0)].astype(float)
        values[..., self.q_index < 0] = np.nan
        return values

    def inner_bounds(self, margin: float) -> tuple[np.ndarray, np.ndarray]:
        """Position limits moved inwards by ``margin`` [rad] (to the middle of
        a range narrower than twice the margin), each shape (n,)."""
        low = self.lower + margin
        high = self.upper - margin
        narrow = low > high
        middle = 0.5 * (self.lower + self.upper)
        low[narrow] = middle[narrow]
        high[narrow] = middle[narrow]
        return low, high

    def acceleration_bounds(self, q: np.ndarray, v: np.ndarray, dt: float,
                            settings: LimitSettings) -> tuple[np.ndarray, np.ndarray]:
        """Bounds on the joint accelerations that respect the limits.

        At constant acceleration ``a`` the joint reaches ``q + v T + a T^2 / 2``
        after ``T``; the bounds keep that within the limits (minus the margin)
        for ``T = dt`` (the next sample) and ``T = horizon`` (so the joint
        brakes before the limit), and keep ``|v + a dt|`` within the velocity
        limit. Where these cannot all hold, only the next-sample position
        bounds are kept: they are always compatible.

        Returns:
            (lower, upper) [rad/s^2], each shape (n,).
        """
        limited = self.q_index >= 0
        unlimited = not limited.all()
        positions = q[self.q_index]
        if unlimited:  # no position limit: +-inf bounds whatever the (placeholder) position
            positions = np.where(limited, positions, 0.0)
        velocities = v[self.v_index]
        low, high = self.inner_bounds(settings.position_margin)
        horizon = max(settings.horizon, dt)
        step_scale, horizon_scale = 2.0 / (dt * dt), 2.0 / (horizon * horizon)
        step_low = step_scale * (low - positions - velocities * dt)
        step_high = step_scale * (high - positions - velocities * dt)
        speed = settings.velocity_fraction * self.velocity
        lower = np.maximum(np.maximum(step_low, horizon_scale * (low - positions - velocities * horizon)),
                           (-speed - velocities) / dt)
        upper = np.minimum(np.minimum(step_high, horizon_scale * (high - positions - velocities * horizon)),
                           (speed - velocities) / dt)
        clash = lower > upper
        if clash.any():
            lower[clash] = step_low[clash]
            upper[clash] = step_high[clash]
        if unlimited:
            return np.clip(lower, -UNBOUNDED, UNBOUNDED), np.clip(upper, -UNBOUNDED, UNBOUNDED)
        return lower, upper


@dataclass(frozen=True)
class FeasibilityReport:
    """Whole-body feasibility of a centroidal plan, from the IK's motion.

    Attributes:
        success: Every QP solved and every threshold of ``config/ik.yaml``
            (``feasibility``) met.
        com_rms_m: RMS CoM tracking error [m].
        com_max_m: Largest CoM tracking error [m].
        contact_drift_m: Largest slide of a contact point while its effector
            is in contact [m].
        joint_limit_margin_min: Smallest distance to a position limit over the
            motion [rad] (negative: violated).
        limit_violations: Samples x joints outside a position or velocity limit.
        torque_ratio_max: Largest |tau| / effort limit over joints and samples,
            tau from RNEA with the planned contact forces [-].
        message: What failed, or a one-line summary.
        touchdown_error_m: Largest distance between a planned contact point and
            where it landed [m].
        qp_failures: Steps whose QP was not solved.
    """

    success: bool
    com_rms_m: float
    com_max_m: float
    contact_drift_m: float
    joint_limit_margin_min: float
    limit_violations: int
    torque_ratio_max: float
    message: str
    touchdown_error_m: float
    qp_failures: int


def generalized_forces(robot: RobotModel, data: pin.Data, q: np.ndarray, v: np.ndarray, a: np.ndarray,
                       contact_forces: dict[str, np.ndarray], kinematics_done: bool = False) -> np.ndarray:
    """Generalised forces the actuators must supply: ``RNEA(q, v, a) - sum J_i^T f_i``.

    Args:
        robot: The robot.
        data: Pinocchio Data to work in.
        q: Configuration, shape (nq,).
        v: Velocity, shape (nv,).
        a: Acceleration, shape (nv,).
        contact_forces: Per effector, forces on the robot at its contact points
            (``points_in_contact_frame`` at the effector's current placement),
            world frame [N], shape (P, 3).
        kinematics_done: ``computeJointJacobians`` and ``updateFramePlacements``
            were already run for ``q`` on ``data``.

    Returns:
        tau [N, N m], shape (nv,): rows 0-5 are the wrench the free flyer would
        need (zero when the forces are consistent with the motion), the rest
        the joint torques.
    """
    model = robot.model
    if not kinematics_done:
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
    external = np.zeros(model.nv)
    for name, forces in contact_forces.items():
        frame = robot.frame_ids[name]
        placement = data.oMf[frame]
        wrench = frame_wrench(robot.config.effectors[name].points_in_contact_frame, placement.rotation, forces)
        external += pin.getFrameJacobian(model, data, frame, LOCAL_WORLD_ALIGNED).T @ wrench
    return pin.rnea(model, data, q, v, a) - external


def feasibility_report(robot: RobotModel, limits: JointLimits, thresholds: FeasibilityThresholds,
                       schedule: ContactSchedule, trajectory: CentroidalTrajectory, times: np.ndarray,
                       q: np.ndarray, v: np.ndarray, a: np.ndarray,
                       ok: np.ndarray) -> tuple[FeasibilityReport, np.ndarray]:
    """Evaluate an IK motion against its plan.

    Args:
        robot: The robot.
        limits: Its joint limits.
        thresholds: Success thresholds.
        schedule: Contact schedule of the plan.
        trajectory: The centroidal reference (CoM, planned contact forces).
        times: Sample times [s], shape (N,).
        q: Configurations, shape (N, nq).
        v: Velocities, shape (N, nv).
        a: Accelerations, shape (N, nv).
        ok: Per step, the QP was solved, shape (N,).

    Returns:
        The report and the CoM of every sample [m], shape (N, 3).
    """
    model = robot.model
    data = model.createData()
    effectors = robot.config.effectors
    com = np.zeros((len(times), 3))
    com_error = np.zeros(len(times))
    torque_ratio = np.zeros(len(times))
    worst_joint = np.zeros(len(times), dtype=int)
    first_points: dict[int, np.ndarray] = {}
    drift = 0.0
    touchdown = 0.0
    effort = np.where(limits.effort > 0, limits.effort, np.inf)
    for k, t in enumerate(times):
        pin.computeJointJacobians(model, data, q[k])
        pin.updateFramePlacements(model, data)
        com[k] = pin.centerOfMass(model, data, q[k], False)
        state = trajectory.state_at(t)
        com_error[k] = np.linalg.norm(com[k] - state.com)
        in_contact = {}
        for name, config in effectors.items():
            interval = schedule.active(name, t)
            if not isinstance(interval, ContactInterval):
                continue
            placement = data.oMf[robot.frame_ids[name]]
            points = placement.translation + config.points_in_contact_frame @ placement.rotation.T
            key = id(interval)
            if key not in first_points:
                first_points[key] = points
                planned = interval.patch.position_world + config.points_in_contact_frame \
                    @ np.asarray(interval.patch.rotation_world).T
                touchdown = max(touchdown, float(np.linalg.norm(points - planned, axis=1).max()))
            drift = max(drift, float(np.linalg.norm(points - first_points[key], axis=1).max()))
            if name in state.contact_forces:
                in_contact[name] = state.contact_forces[name]
        tau = generalized_forces(robot, data, q[k], v[k], a[k], in_contact, kinematics_done=True)
        ratios = np.abs(tau[limits.v_index]) / effort
        worst_joint[k] = int(np.argmax(ratios))
        torque_ratio[k] = ratios[worst_joint[k]]

    positions = limits.positions(q)
    with np.errstate(invalid="ignore"):
        margins = np.minimum(positions - limits.lower, limits.upper - positions)
        position_violations = int(np.sum(margins < -1e-9))
    velocity_violations = int(np.sum(np.abs(v[:, limits.v_index]) > limits.velocity * (1 + 1e-9)))
    margin_min = float(np.nanmin(margins)) if np.any(np.isfinite(margins)) else float("inf")
    com_rms = float(np.sqrt(np.mean(com_error ** 2)))
    qp_failures = int(np.sum(~np.asarray(ok, dtype=bool)))
    k_torque = int(np.argmax(torque_ratio))

    failures = []
    if qp_failures:
        failures.append(f"{qp_failures} QP steps failed")
    if com_rms > thresholds.com_rms_max:
        failures.append(f"CoM RMS error {com_rms * 1e3:.1f} mm > {thresholds.com_rms_max * 1e3:.1f} mm")
    if drift > thresholds.contact_drift_max:
        failures.append(f"contact drift {drift * 1e3:.2f} mm > {thresholds.contact_drift_max * 1e3:.2f} mm")
    if touchdown > thresholds.touchdown_error_max:
        failures.append(f"touch-down error {touchdown * 1e3:.1f} mm > "
                        f"{thresholds.touchdown_error_max * 1e3:.1f} mm")
    if position_violations + velocity_violations:
        failures.append(f"{position_violations} position and {velocity_violations} velocity limit violations")
    if torque_ratio[k_torque] > thresholds.torque_ratio_max:
        failures.append(f"torque {torque_ratio[k_torque]:.2f} x the effort limit of "
                        f"{limits.names[worst_joint[k_torque]]} at t = {times[k_torque]:.2f} s")
    message = "; ".join(failures) if failures else (
        f"feasible: CoM RMS {com_rms * 1e3:.2f} mm, drift {drift * 1e3:.3f} mm, "
        f"margin {margin_min:.3f} rad, torque ratio {torque_ratio[k_torque]:.2f} "
        f"({limits.names[worst_joint[k_torque]]})")
    report = FeasibilityReport(
        success=not failures, com_rms_m=com_rms, com_max_m=float(com_error.max()),
        contact_drift_m=drift, joint_limit_margin_min=margin_min,
        limit_violations=position_violations + velocity_violations,
        torque_ratio_max=float(torque_ratio[k_torque]), message=message,
        touchdown_error_m=touchdown, qp_failures=qp_failures)
    return report, com
