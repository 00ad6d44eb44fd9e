"""ik node: whole-body IK (wb_ik) on every centroidal reference.

Event driven: each ``centroidal_reference`` message of the active plan (the
plan_id of the newest ``contact_sequence``) gives one IK step, so replaying a
bag's references re-runs the IK exactly. Outputs, stamped with the
reference's stamp and carrying its plan through ``header.frame_id`` of the
world frame:

* ``joint_states`` (sensor_msgs/JointState): actuated joints q, v;
* ``joint_trajectory`` (trajectory_msgs/JointTrajectory): one point with
  q, v, a of the actuated joints at the reference time;
* ``ik/centroidal_state`` (lpg_msgs/CentroidalState): CoM, CoM velocity and
  angular momentum of the IK's whole-body motion (Pinocchio), i.e. what the
  robot would actually do; its distance to the reference is the tracking error;
* ``ik/base_pose`` (geometry_msgs/PoseStamped): the free-flyer pose.

An IK step that fails reports an ERROR on ``lpg/status`` (source ``ik``).
"""

from __future__ import annotations

import argparse
import sys
import traceback

import numpy as np
from geometry_msgs.msg import PoseStamped
from lpg_msgs.msg import CentroidalState as CentroidalStateMsg
from lpg_msgs.msg import ContactSequence as ContactSequenceMsg
from lpg_msgs.msg import SolverStatus

from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
from wb_ik import IkError, IkSettings, WholeBodyIk

from ..contacts import ContactSequence
from ..robot import load_robot
from ..trajectory import CentroidalState
from .common import (CountingNode, QOS_LATCHED, QOS_STREAM, TOPIC_BASE_POSE, TOPIC_IK_STATE, TOPIC_JOINT_STATES,
                     TOPIC_JOINT_TRAJECTORY, TOPIC_REFERENCE, TOPIC_SEQUENCE, TOPIC_STATUS, status_msg)
from .conversions import point_msg, sequence_from_msg, state_from_msg, state_to_msg, time_from_msg

SOURCE = "ik"
OUTAGE_PERIODS = 3.0
"""A gap between references longer than this many periods is an outage [-]."""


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

    Parameters (ROS):
        robot (str): Robot [talos] (a sequence naming another one switches).
        ik_config (str): YAML file of IkSettings ('' = wb_ik's default).
        rate (float): Expected reference rate [Hz]: the first step integrates
            over 1 / rate, later ones over the last gap between references
            (1 / rate again after a gap of more than ``OUTAGE_PERIODS``).
        max_step (float): Longest IK integration step [s] (default 0.005):
            a longer gap is split into sub-steps that track the reference
            propagated with its CoM acceleration.
        world_frame (str): Frame of the outputs [world].
    """

    def __init__(self, **node_options) -> None:
        super().__init__("ik", **node_options)
        robot_name = str(self.declare_parameter("robot", "talos").value)
        config = str(self.declare_parameter("ik_config", "").value)
        self.rate = float(self.declare_parameter("rate", 100.0).value)
        self.max_step = float(self.declare_parameter("max_step", 0.005).value)
        self.world_frame = str(self.declare_parameter("world_frame", "world").value)
        self.settings = IkSettings.from_yaml(config) if config else IkSettings.from_yaml()
        self._set_robot(robot_name)  # before the publishers: their appearance means "ready"
        self.joint_state_publisher = self.create_publisher(JointState, TOPIC_JOINT_STATES, QOS_STREAM)
        self.joint_trajectory_publisher = self.create_publisher(JointTrajectory, TOPIC_JOINT_TRAJECTORY,
                                                                QOS_STREAM)
        self.state_publisher = self.create_publisher(CentroidalStateMsg, TOPIC_IK_STATE, QOS_STREAM)
        self.base_publisher = self.create_publisher(PoseStamped, TOPIC_BASE_POSE, QOS_STREAM)
        self.status_publisher = self.create_publisher(SolverStatus, TOPIC_STATUS, QOS_STREAM)
        self.create_subscription(ContactSequenceMsg, TOPIC_SEQUENCE, self._on_sequence, QOS_LATCHED)
        self.create_subscription(CentroidalStateMsg, TOPIC_REFERENCE, self.on_reference, QOS_STREAM)
        self.sequence: ContactSequence | None = None
        self.start_s = 0.0
        self._last_time_s: float | None = None
        self.steps = 0
        self.failures = 0
        self.com_errors: list[float] = []
        self.ignored = 0

    def _set_robot(self, name: str) -> None:
        self.robot = load_robot(name)
        self.ik = WholeBodyIk(self.robot, self.settings)
        model = self.robot.model
        # Joint 0 is the universe, 1 the free flyer; the rest are actuated, one DoF each.
        self.joint_names = [model.names[j] for j in range(2, model.njoints)]
        self._initialised = False

    def _on_sequence(self, msg: ContactSequenceMsg) -> None:
        sequence, start_s = sequence_from_msg(msg)
        if sequence.robot != self.robot.config.name:
            self._set_robot(sequence.robot)
        self.sequence, self.start_s = sequence, start_s

    def on_reference(self, msg: CentroidalStateMsg) -> None:
        """One IK step on a reference of the active plan; never raises (a
        library failure is reported on lpg/status and the node goes on)."""
        try:
            self._step(msg)
        except Exception as error:  # noqa: BLE001  (the node must survive any IK failure)
            self.steps += 1
            self.failures += 1
            self.get_logger().error(f"IK raised: {error!r}\n{traceback.format_exc()}")
            self.status_publisher.publish(status_msg(
                SOURCE, time_from_msg(msg.header.stamp), SolverStatus.ERROR, plan_id=msg.plan_id,
                active_plan_id=msg.plan_id, error_reason="ik_failed", message=f"IK raised: {error!r}"))

    def _step(self, msg: CentroidalStateMsg) -> None:
        if self.sequence is None or msg.plan_id != self.sequence.plan_id:
            self.ignored += 1  # a reference of a plan we have not seen yet or replaced
            return
        time_s = time_from_msg(msg.header.stamp)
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
        try:
            for k in range(substeps):
                step = self.ik.step(reference.time + k * h, propagated(reference, k * h), self.sequence, h)
                ok = bool(step.ok) and bool(np.all(np.isfinite(step.a)))
                if k == 0:
                    a = np.asarray(step.a)
                if not ok:
                    why = f"{step.status} (sub-step {k + 1}/{substeps})"
                    break
        except IkError as error:
            ok, why = False, str(error)
        self.steps += 1
        if not ok:
            self.failures += 1
            self.status_publisher.publish(status_msg(
                SOURCE, time_s, SolverStatus.ERROR, plan_id=msg.plan_id, active_plan_id=msg.plan_id,
                plan_time=reference.time, plan_duration=self.sequence.duration, error_reason="ik_failed",
                message=f"IK step failed at plan time {reference.time:.3f} s: {why}"))
            return
        self._publish(msg, q, v, a, reference)

    def _publish(self, reference_msg: CentroidalStateMsg, q: np.ndarray, v: np.ndarray, a: np.ndarray,
                 reference: CentroidalState) -> None:
        import pinocchio as pin

        header = reference_msg.header
        joint_state = JointState(name=self.joint_names, position=q[7:].tolist(), velocity=v[6:].tolist())
        joint_state.header = header
        self.joint_state_publisher.publish(joint_state)
        trajectory = JointTrajectory(joint_names=self.joint_names, points=[JointTrajectoryPoint(
            positions=q[7:].tolist(), velocities=v[6:].tolist(), accelerations=a[6:].tolist())])
        trajectory.header = header
        self.joint_trajectory_publisher.publish(trajectory)
        model, data = self.robot.model, self.robot.data
        com = pin.centerOfMass(model, data, q, v)
        momentum = pin.computeCentroidalMomentum(model, data, q, v)
        state = CentroidalState(reference.time, com.copy(), data.vcom[0].copy(), np.zeros(3),
                                np.asarray(momentum.angular).copy(), np.zeros(3))
        out = state_to_msg(state, self.start_s, reference_msg.plan_id, self.world_frame, {})
        self.state_publisher.publish(out)
        self.com_errors.append(float(np.linalg.norm(com - reference.com)))
        pose = PoseStamped()
        pose.header = header
        pose.pose.position = point_msg(q[:3])
        pose.pose.orientation.x, pose.pose.orientation.y, pose.pose.orientation.z, pose.pose.orientation.w = \
            (float(x) for x in q[3:7])
        self.base_publisher.publish(pose)


def main(argv: list[str] | None = None) -> int:
    """Run the node alone: ``python -m centroidal_lpg.nodes.ik_node``."""
    from .process import spin_node

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="talos")
    parser.add_argument("--ik-config", default="")
    parser.add_argument("--rate", type=float, default=100.0, help="expected reference rate [Hz]")
    args, ros_args = parser.parse_known_args(argv)
    return spin_node(IkNode, ros_args, {"robot": args.robot, "ik_config": args.ik_config, "rate": args.rate})


if __name__ == "__main__":
    sys.exit(main())
