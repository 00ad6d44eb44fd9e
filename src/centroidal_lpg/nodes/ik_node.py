"""ik node: whole-body IK (wb_ik) on every centroidal reference.

Event driven: each ``centroidal_reference`` message gives one IK step, so
replaying a bag's references re-runs the IK exactly. The lpg decides which
plan is active; the IK follows the ``plan_id`` of the references it
receives (it keeps the last few sequences of ``contact_sequence`` by id)
and continues from its own state across a plan switch. Outputs, stamped with the
reference's stamp and carrying its plan through ``header.frame_id`` of the
world frame:

* ``joint_states`` (sensor_msgs/JointState): actuated joints q, v and the
  torques tau [N m] of the inverse dynamics (``wb_ik.dynamics``: with contact
  forces in the friction cones, the base rows of M a + h = S^T tau + J^T f met);
* ``joint_trajectory`` (trajectory_msgs/JointTrajectory): one point with
  q, v, a and those torques (``effort``) of the actuated joints at the reference time;
* ``ik/centroidal_state`` (lpg_msgs/CentroidalState): CoM, CoM velocity and
  acceleration, angular momentum and its rate of the IK's whole-body motion
  (Pinocchio), i.e. what the robot would actually do; its distance to the reference is the tracking error
  (also on ``ik/latest_state``, latched: where the robot is for a restarted lpg);
* ``ik/base_pose`` (geometry_msgs/PoseStamped): the free-flyer pose;
* ``ik/base_twist`` / ``ik/base_accel`` (geometry_msgs/TwistStamped,
  AccelStamped): the free flyer's velocity v[:6] and acceleration a[:6] in
  the base frame (Pinocchio's convention), so that the whole-body dynamics
  of a bag can be checked without differencing the poses.

An IK step that fails reports an ERROR on ``lpg/status`` (source ``ik``) at
once, and the IK holds its state (a failing streak is reported once a
second after its first failure). A step without dynamically feasible
forces and torques (a torque over its limit, a friction cone, a contact
that would have to pull) is published with the least-violating ones and
reported as a WARN ``dynamics_infeasible`` naming the binding limit
(``error_field`` ``<kind>:<joint or effector>``) at once, then at most once
a second per limit. While a plan runs, no reference for more
than 3 periods is reported once per outage (WARN ``stale_reference``).
"""

from __future__ import annotations

import collections
import sys
import traceback
from typing import Callable

import numpy as np
from geometry_msgs.msg import AccelStamped, PoseStamped, TwistStamped
from lpg_msgs.msg import CentroidalState as CentroidalStateMsg
from lpg_msgs.msg import ContactSequence as ContactSequenceMsg
from lpg_msgs.msg import CentroidalTrajectory as CentroidalTrajectoryMsg
from lpg_msgs.msg import SolverStatus
from rcl_interfaces.msg import SetParametersResult
from rclpy.parameter import Parameter

from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
from wb_ik import IkError, IkSettings, WholeBodyIk
from wb_ik.dynamics import DynamicsResult, InverseDynamics, contact_loads

from ..contacts import ContactSequence
from ..rate import RateMonitor
from ..robot import load_robot
from ..trajectory import CentroidalState
from .common import (CountingNode, QOS_LATCHED, QOS_STREAM, TOPIC_BASE_ACCEL, TOPIC_BASE_POSE, TOPIC_BASE_TWIST,
                     TOPIC_IK_LATEST, TOPIC_IK_STATE,
                     TOPIC_JOINT_STATES, TOPIC_JOINT_TRAJECTORY, TOPIC_REFERENCE, TOPIC_SEQUENCE, TOPIC_STATUS,
                     TOPIC_TRAJECTORY, now_s,
                     status_msg)
from .conversions import (point_msg, sequence_from_msg, stamp_ns, state_from_msg, state_to_msg, time_from_msg,
                          trajectory_from_msg, vector_msg)
from .parameters import IK_PREFIX, declare, ik_gain_specs, ik_node_specs, ik_settings_with, refusal

SOURCE = "ik"
OUTAGE_PERIODS = 3.0
"""A gap between references longer than this many periods is an outage [-]."""
KEPT_SEQUENCES = 16
"""Sequences kept by plan id (references of a plan being replaced still arrive)."""
KEPT_HORIZONS = 16
"""Horizons kept by plan id and stamp, for sub-steps on the horizon of a reference's own tick."""


def propagated(reference: CentroidalState, tau: float) -> CentroidalState:
    """``reference`` moved ``tau`` [s] ahead with constant CoM acceleration and
    momentum rate (for IK sub-steps between two references)."""
    if tau == 0.0:
        return reference
    return CentroidalState(reference.time + tau,
                           reference.com + reference.com_velocity * tau + 0.5 * reference.com_acceleration * tau**2,
                           reference.com_velocity + reference.com_acceleration * tau, reference.com_acceleration,
                           reference.angular_momentum + reference.angular_momentum_rate * tau,
                           reference.angular_momentum_rate, reference.contact_forces)


class IkNode(CountingNode):
    """Second-order whole-body IK tracking the centroidal reference.

    Parameters (ROS; ranges, descriptions and defaults in
    :mod:`.parameters`, docs/ros_pipeline.md):
        robot (str): Robot [talos] (a sequence naming another one switches).
        ik_config (str): YAML file of IkSettings ('' = wb_ik's default).
        rate (float): Expected reference rate [Hz] in (0, 1000]: the first
            step integrates over 1 / rate, later ones over the last gap
            between references (1 / rate again after a gap of more than
            ``OUTAGE_PERIODS``).
        max_step (float): Longest IK integration step [s] in (0, 0.1]
            (default 0.005): a longer gap is split into sub-steps that track
            the reference propagated with its CoM acceleration.
        ik.<task>.<gain> (float): The IK's task weights and PD gains
            (``IkSettings``: ``com``, ``trunk``, ``posture``, ``swing`` with
            ``weight``, ``kp``, ``kd``; ``angular_momentum`` with ``weight``,
            ``kd``; ``contact`` with ``kp``, ``kd`` and the integer
            ``projection_iterations`` in [0, 10]), >= 0 and finite; defaults
            from ``ik_config``.
        world_frame (str): Frame of the outputs [world].
        ``rate``, ``max_step`` and the gains are applied from the next IK
        step on; ``robot``, ``ik_config`` and ``world_frame`` are read-only.
        A value out of range is refused with the reason, at a set and at
        start (an override or ``--params-file``: the constructor raises).
    """

    def __init__(self, **node_options) -> None:
        super().__init__("ik", **node_options)
        self._specs = ik_node_specs()
        # registered before declaring: an override or --params-file value is checked too
        self.add_on_set_parameters_callback(self._check_parameters)
        values = declare(self, self._specs)
        robot_name = str(values["robot"])
        config = str(values["ik_config"])
        self.rate = float(values["rate"])
        self.max_step = float(values["max_step"])
        self.world_frame = str(values["world_frame"])
        settings = IkSettings.from_yaml(config) if config else IkSettings.from_yaml()
        gains = ik_gain_specs(settings)  # their defaults are the settings file's
        self._specs += gains
        self.settings = ik_settings_with(settings, declare(self, gains))
        self._set_robot(robot_name)  # before the publishers: their appearance means "ready"
        self.joint_state_publisher = self.create_publisher(JointState, TOPIC_JOINT_STATES, QOS_STREAM)
        self.joint_trajectory_publisher = self.create_publisher(JointTrajectory, TOPIC_JOINT_TRAJECTORY,
                                                                QOS_STREAM)
        self.state_publisher = self.create_publisher(CentroidalStateMsg, TOPIC_IK_STATE, QOS_STREAM)
        self.latest_publisher = self.create_publisher(CentroidalStateMsg, TOPIC_IK_LATEST, QOS_LATCHED)
        self.base_publisher = self.create_publisher(PoseStamped, TOPIC_BASE_POSE, QOS_STREAM)
        self.base_twist_publisher = self.create_publisher(TwistStamped, TOPIC_BASE_TWIST, QOS_STREAM)
        self.base_accel_publisher = self.create_publisher(AccelStamped, TOPIC_BASE_ACCEL, QOS_STREAM)
        self.status_publisher = self.create_publisher(SolverStatus, TOPIC_STATUS, QOS_STREAM)
        self.create_subscription(ContactSequenceMsg, TOPIC_SEQUENCE, self._on_sequence, QOS_LATCHED)
        # the horizon's subscription first: an executor with both ready takes it first
        self._horizons: collections.OrderedDict[tuple[int, int], CentroidalTrajectoryMsg] = collections.OrderedDict()
        self.create_subscription(CentroidalTrajectoryMsg, TOPIC_TRAJECTORY, self._on_horizon, QOS_STREAM)
        self.create_subscription(CentroidalStateMsg, TOPIC_REFERENCE, self.on_reference, QOS_STREAM)
        self.sequence: ContactSequence | None = None
        self.start_s = 0.0
        self._sequences: collections.OrderedDict[int, tuple[ContactSequence, float]] = collections.OrderedDict()
        self._last_time_s: float | None = None
        self._references = RateMonitor(self.rate)
        self._failing_since_s: float | None = None
        self._stale_reported_s = -float("inf")
        self._failure_reported_s = -float("inf")
        self._infeasible_reported_s: dict[str, float] = {}  # binding limit -> when last reported
        self.steps = 0
        self.failures = 0
        self.com_errors: list[float] = []
        self.ignored = 0
        self.create_timer(1.0 / self.rate, self._watch)
        # last: applying a change needs the IK and the reference watch (declaring calls it too)
        self.add_post_set_parameters_callback(self._apply_parameters)

    def _set_robot(self, name: str) -> None:
        self.robot = load_robot(name)
        self.ik = WholeBodyIk(self.robot, self.settings)
        self.dynamics = InverseDynamics(self.robot, self.ik.limits, self.settings.dynamics)
        model = self.robot.model
        # Joint 0 is the universe, 1 the free flyer; the rest are actuated, one DoF each.
        self.joint_names = [model.names[j] for j in range(2, model.njoints)]
        self._initialised = False

    def _check_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        """Refuse a value out of its parameter's range, saying why."""
        reason = refusal(self._specs, {parameter.name: parameter.value for parameter in parameters})
        return SetParametersResult(successful=not reason, reason=reason)

    def _apply_parameters(self, parameters: list[Parameter]) -> None:
        """Take accepted values: every one from the next IK step on."""
        values = {parameter.name: parameter.value for parameter in parameters}
        self.rate = float(values.get("rate", self.rate))
        self._references.rate_hz = self.rate  # a stale reference is 3 periods of the new rate
        self.max_step = float(values.get("max_step", self.max_step))
        gains = {name: value for name, value in values.items() if name.startswith(IK_PREFIX)}
        if gains:
            self.settings = ik_settings_with(self.settings, gains)
            self.ik.settings = self.settings  # WholeBodyIk.step reads its settings once per step

    def _on_sequence(self, msg: ContactSequenceMsg) -> None:
        sequence, start_s = sequence_from_msg(msg)
        if sequence.robot != self.robot.config.name:
            self._set_robot(sequence.robot)
        self._sequences[sequence.plan_id] = (sequence, start_s)
        while len(self._sequences) > KEPT_SEQUENCES:
            self._sequences.popitem(last=False)

    def _on_horizon(self, msg: CentroidalTrajectoryMsg) -> None:
        # by plan and stamp, a few ticks deep: an ik behind the references still finds its tick's
        self._horizons[(msg.plan_id, stamp_ns(msg.header.stamp))] = msg
        while len(self._horizons) > KEPT_HORIZONS:
            self._horizons.popitem(last=False)

    def _substep_reference(self, msg: CentroidalStateMsg, reference: CentroidalState
                           ) -> Callable[[float], CentroidalState]:
        """The reference ``tau`` [s] after this one: on the horizon of the same tick (same plan,
        first knot at the reference's stamp) when it has arrived, else extrapolated at
        constant rates (at 10 Hz that missed the plan by 20 N on the base rows)."""
        horizon = self._horizons.get((msg.plan_id, stamp_ns(msg.header.stamp)))
        if horizon is None or not horizon.knots:
            return lambda tau: propagated(reference, tau)
        trajectory = trajectory_from_msg(horizon, self.start_s, self.robot.mass)
        return lambda tau: reference if tau == 0.0 else trajectory.state_at(reference.time + tau)

    def _watch(self) -> None:
        """Report references that stopped while a plan runs (once per outage, at most once a second)."""
        now = now_s(self)
        running = self.sequence is not None and now < self.start_s + self.sequence.duration
        if running and self._references.is_stale(now) and not self._references.stale_reported \
                and now - self._stale_reported_s >= 1.0:
            self._references.stale_reported, self._stale_reported_s = True, now
            text = (f"no centroidal_reference for {self._references.gap(now):.2f} s while plan "
                    f"{self.sequence.plan_id} runs; the IK holds its state")
            self.get_logger().warning(text)
            self.status_publisher.publish(status_msg(
                SOURCE, now, SolverStatus.WARN, plan_id=self.sequence.plan_id,
                active_plan_id=self.sequence.plan_id, error_reason="stale_reference", message=text))

    def on_reference(self, msg: CentroidalStateMsg) -> None:
        """One IK step on a reference of the active plan; never raises (a
        library failure is reported on lpg/status and the node goes on)."""
        try:
            self._step(msg)
        except Exception as error:  # noqa: BLE001  (the node must survive any IK failure)
            self.steps += 1
            self.get_logger().error(f"IK raised: {error!r}\n{traceback.format_exc()}")
            self._failed(msg, time_from_msg(msg.header.stamp), f"IK raised: {error!r}")

    def _failed(self, msg: CentroidalStateMsg, time_s: float, why: str) -> None:
        """Count a failed step; report it at once, then once a second while failures go on."""
        self.failures += 1
        if self._failing_since_s is None:
            self._failing_since_s = time_s
        elif time_s - self._failure_reported_s < 1.0:
            return
        self._failure_reported_s = time_s
        streak = f" (failing since t = {self._failing_since_s:.3f} s)" if time_s > self._failing_since_s else ""
        duration = self.sequence.duration if self.sequence is not None else 0.0
        self.status_publisher.publish(status_msg(
            SOURCE, time_s, SolverStatus.ERROR, plan_id=msg.plan_id, active_plan_id=msg.plan_id,
            plan_time=time_s - self.start_s, plan_duration=duration, error_reason="ik_failed",
            message=f"{why}; the IK holds its state{streak}"))

    def _step(self, msg: CentroidalStateMsg) -> None:
        time_s = time_from_msg(msg.header.stamp)
        self._references.event(now_s(self))
        known = self._sequences.get(msg.plan_id)
        if known is None:
            self.ignored += 1  # a reference of a plan whose sequence never reached this node
            return
        # the plan's start as the lpg runs it (later than the sequence's stamp after a resumed outage)
        self.sequence, self.start_s = known[0], time_s - msg.plan_time
        reference = state_from_msg(msg, self.start_s)
        if not self._initialised:
            # start on the plan's own CoM at the first reference's time
            self.ik.reset(self.ik.initial_configuration(self.sequence, com_world=reference.com,
                                                        time_s=reference.time))
            self._initialised = True
        dt = 1.0 / self.rate if self._last_time_s is None else time_s - self._last_time_s
        self._last_time_s = time_s
        if dt > OUTAGE_PERIODS / self.rate:
            # an outage of the references (the lpg restarted), not the rate:
            # the next one comes a period later, do not propagate across the gap
            dt = 1.0 / self.rate
        # The IK holds the state at this reference's time; step() returns the
        # acceleration now and integrates to the next reference (assumed one gap ahead).
        q, v = self.ik.q.copy(), self.ik.v.copy()
        dt = dt if dt > 0 else 1.0 / self.rate
        substeps = max(1, int(np.ceil(dt / self.max_step - 1e-9)))
        h = dt / substeps
        a, ok, why = np.zeros(len(v)), True, ""
        # one step (a rate at or above 1 / max_step) needs no reference ahead
        ahead = self._substep_reference(msg, reference) if substeps > 1 else (lambda tau: reference)
        try:
            for k in range(substeps):
                step = self.ik.step(reference.time + k * h, ahead(k * h), self.sequence, h)
                ok = bool(step.ok) and bool(np.all(np.isfinite(step.a)))
                if k == 0:
                    a = np.asarray(step.a)
                if not ok:
                    why = f"{step.status} (sub-step {k + 1}/{substeps})"
                    break
        except IkError as error:
            ok, why = False, str(error)
        if not ok:
            self.ik.q, self.ik.v = q, v  # hold: a failed step's state is no place to go on from
            self._failed(msg, time_s, f"IK step failed at plan time {reference.time:.3f} s: {why}")
            self.steps += 1
            return
        self._failing_since_s = None
        loads = contact_loads(self.robot, self.ik.schedule(self.sequence), reference.time, reference)
        dynamics = self.dynamics.solve(q, v, a, loads)
        if not dynamics.feasible:
            self._infeasible(msg, time_s, reference.time, dynamics)
        self._publish(msg, q, v, a, reference, dynamics)
        self.steps += 1  # last: a runner that waits for the steps then finds their outputs published

    def _infeasible(self, msg: CentroidalStateMsg, time_s: float, plan_time_s: float,
                    dynamics: DynamicsResult) -> None:
        """WARN that a step has no dynamically feasible forces and torques: at once, then at
        most once a second per binding limit."""
        limit = f"{dynamics.binding.kind}:{dynamics.binding.name}"
        if time_s - self._infeasible_reported_s.get(limit, -float("inf")) < 1.0:
            return
        self._infeasible_reported_s[limit] = time_s
        duration = self.sequence.duration if self.sequence is not None else 0.0
        self.status_publisher.publish(status_msg(
            SOURCE, time_s, SolverStatus.WARN, plan_id=msg.plan_id, active_plan_id=msg.plan_id,
            plan_time=time_s - self.start_s, plan_duration=duration, error_reason="dynamics_infeasible",
            error_field=limit, message=f"at plan time {plan_time_s:.3f} s: {dynamics.message}"))

    def _publish(self, reference_msg: CentroidalStateMsg, q: np.ndarray, v: np.ndarray, a: np.ndarray,
                 reference: CentroidalState, dynamics: DynamicsResult) -> None:
        import pinocchio as pin

        header = reference_msg.header
        effort = dynamics.tau.tolist()  # JointLimits order: the joints after the free flyer, as joint_names
        joint_state = JointState(name=self.joint_names, position=q[7:].tolist(), velocity=v[6:].tolist(),
                                 effort=effort)
        joint_state.header = header
        self.joint_state_publisher.publish(joint_state)
        trajectory = JointTrajectory(joint_names=self.joint_names, points=[JointTrajectoryPoint(
            positions=q[7:].tolist(), velocities=v[6:].tolist(), accelerations=a[6:].tolist(), effort=effort)])
        trajectory.header = header
        self.joint_trajectory_publisher.publish(trajectory)
        model, data = self.robot.model, self.robot.data
        # h_G and its rate for (q, v, a), with the CoM: dh_G = (m c'', dL/dt)
        pin.computeCentroidalMomentumTimeVariation(model, data, q, v, a)
        com = data.com[0].copy()
        mass = self.robot.mass
        state = CentroidalState(reference.time, com, np.asarray(data.hg.linear) / mass,
                                np.asarray(data.dhg.linear) / mass, np.asarray(data.hg.angular).copy(),
                                np.asarray(data.dhg.angular).copy())
        out = state_to_msg(state, self.start_s, reference_msg.plan_id, self.world_frame, {})
        self.state_publisher.publish(out)
        self.latest_publisher.publish(out)
        self.com_errors.append(float(np.linalg.norm(com - reference.com)))
        pose = PoseStamped()
        pose.header = header
        pose.pose.position = point_msg(q[:3])
        pose.pose.orientation.x, pose.pose.orientation.y, pose.pose.orientation.z, pose.pose.orientation.w = \
            (float(x) for x in q[3:7])
        self.base_publisher.publish(pose)
        twist = TwistStamped()
        twist.header = header
        twist.twist.linear, twist.twist.angular = vector_msg(v[:3]), vector_msg(v[3:6])
        self.base_twist_publisher.publish(twist)
        accel = AccelStamped()
        accel.header = header
        accel.accel.linear, accel.accel.angular = vector_msg(a[:3]), vector_msg(a[3:6])
        self.base_accel_publisher.publish(accel)


def main(argv: list[str] | None = None) -> int:
    """Run the node alone: ``python -m centroidal_lpg.nodes.ik_node``."""
    from .process import flag_parser, given, spin_node

    parser = flag_parser(__doc__)
    parser.add_argument("--robot")
    parser.add_argument("--ik-config")
    parser.add_argument("--rate", type=float, help="expected reference rate [Hz]")
    args, ros_args = parser.parse_known_args(argv)
    return spin_node(IkNode, ros_args, given(args))


if __name__ == "__main__":
    sys.exit(main())
