"""sim node: the robot in MuJoCo, driven by the tracking controller.

Takes the contact sequence (``contact_sequence``), the LPG's horizon
(``centroidal_trajectory``) and pushes (``push``, geometry_msgs/WrenchStamped
in the world frame, applied at the base's CoM for the ``push_duration``
parameter from the next physics step). Steps the physics at ``physics_rate``
and publishes at ``publish_rate``: ``joint_states`` (position, velocity,
applied effort), ``base_pose``, ``centroidal_state_measured`` (c, dc, L from
Pinocchio on the measured state; per effector in contact the measured wrench
about its frame origin and one point force at its centre of pressure) and
``/clock`` (the simulation time, for nodes run with use_sim_time). On
``lpg/status`` (source ``sim``) it says once that the robot fell (ERROR
``fell``) and, timer-driven, once per plan that the physics runs slower than
the wall clock (WARN ``slower_than_real_time``, with the factor).

Without a sequence it holds the reference posture; when ``plan_source`` is
``quasi_static`` it tracks wb_ik's quasi-static stand-in plan instead of
waiting for the LPG. A newer sequence takes over with the LPG's first
horizon of it; until then the running plan (or its end, standing) is
tracked. Time is injectable: with ``use_timer = false`` the owner calls
:meth:`SimNode.advance`; otherwise a wall-clock timer advances the
simulation by one publish period per period.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np
from geometry_msgs.msg import PoseStamped, WrenchStamped
from lpg_msgs.msg import CentroidalState as CentroidalStateMsg
from lpg_msgs.msg import CentroidalTrajectory as CentroidalTrajectoryMsg
from lpg_msgs.msg import ContactForce, ContactPointForce
from lpg_msgs.msg import ContactSequence as ContactSequenceMsg
from lpg_msgs.msg import SolverStatus
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from centroidal_lpg.contacts import ContactSequence
from centroidal_lpg.nodes.common import (QOS_LATCHED, QOS_STREAM, TOPIC_MEASURED, TOPIC_SEQUENCE, TOPIC_STATUS,
                                         TOPIC_TRAJECTORY, CountingNode, status_msg)
from centroidal_lpg.nodes.conversions import (point_msg, sequence_from_msg, time_to_msg, trajectory_from_msg,
                                              vector_msg, xyz_of)
from centroidal_lpg.robot import load_robot
from centroidal_lpg.scenario import load_scenario
from centroidal_lpg.trajectory import CentroidalState

from .closed_loop import FALL_HEIGHT_RATIO, FALL_TILT, RunLog, fallen
from .controller import ControllerSettings, TrackingController, WholeBodyReference, standing_forces
from .model import SimSettings, link_effectors
from ..reference import quasi_static_reference
from .reference import PlanReference, initial_configuration
from .simulator import ContactWrench, MeasuredState, Push, Simulator

TOPIC_PUSH = "push"
TOPIC_BASE = "base_pose"
PLAN_SOURCES = ("topic", "quasi_static")
SOURCE = "sim"
REAL_TIME_WINDOW_S = 5.0
"""Wall time over which the timer-driven physics' real-time factor is measured [s]."""
REAL_TIME_WARN = 0.9
"""Real-time factor below which a running plan gets one WARN ``slower_than_real_time``."""


class SimNode(CountingNode):
    """MuJoCo simulation of the robot with the tracking controller.

    Parameters (ROS):
        robot (str): Robot [talos].
        scenario (str): Scenario name or YAML path whose ``terrain`` boxes
            are built into the world (stairs, handrail), and whose effectors
            on joint frames (a gripper on the handrail) get a collision
            sphere; '' for flat ground [''].
        physics_rate (float): Physics steps per second [Hz] [500].
        publish_rate (float): Measurement publishing rate [Hz] [100].
        push_duration (float): Duration of a push from the ``push`` topic [s] [0.1].
        plan_source (str): ``topic`` (track ``centroidal_trajectory``) or
            ``quasi_static`` (track the stand-in plan built here) [topic].
        use_timer (bool): Advance with a wall-clock timer [true].
        wait_for_sequence (bool): Keep the simulation time at 0 (publishing
            only ``/clock``) until the first contact sequence arrives, then
            stand on its first placements and run [false]. For a suite that
            follows this node's ``/clock``: the plan is timed on the
            physics' clock and nothing moves before it.
        planner_lead (float): Timer-driven, while a plan from the topic is
            due, the physics waits rather than run more than this ahead of
            the LPG's newest horizon of it (of the plan's start before its
            first horizon) [s] [0: never waits]. After a wait that ran out
            (``planner_wait``) the lead grows to twice the spacing of the
            horizons around it, at most doubling per such wait (a lowered
            LPG rate does not deadlock twice); the spacing of late ticks
            never grows it (a slow LPG ticks when it can, at the held clock:
            growing from that let the physics run a whole solve ahead). For a suite on this
            ``/clock``: it then runs at the LPG's pace where that is slower
            than the physics, and a slow solve never leaves the robot on a
            stale horizon.
        planner_wait (float): Longest wall time of one such wait; then the
            physics runs on until the LPG's next horizon, with one WARN
            ``planner_late`` [s] [5.0].
        world_frame (str): Frame of the outputs [world].
        keep_log (bool): Record every physics step in :attr:`log` (a
            :class:`RunLog`, for :func:`closed_loop.metrics`) [false: a
            node left running would grow without bound].
    """

    def __init__(self, **node_options) -> None:
        super().__init__("sim", **node_options)
        robot_name = str(self.declare_parameter("robot", "talos").value)
        scenario = str(self.declare_parameter("scenario", "").value)
        physics_rate = float(self.declare_parameter("physics_rate", 500.0).value)
        self.publish_period = 1.0 / float(self.declare_parameter("publish_rate", 100.0).value)
        self.push_duration = float(self.declare_parameter("push_duration", 0.1).value)
        self.plan_source = str(self.declare_parameter("plan_source", "topic").value)
        use_timer = bool(self.declare_parameter("use_timer", True).value)
        self.wait_for_sequence = bool(self.declare_parameter("wait_for_sequence", False).value)
        self.planner_lead = float(self.declare_parameter("planner_lead", 0.0).value)
        self.planner_wait = float(self.declare_parameter("planner_wait", 5.0).value)
        self.world_frame = str(self.declare_parameter("world_frame", "world").value)
        keep_log = bool(self.declare_parameter("keep_log", False).value)
        if self.plan_source not in PLAN_SOURCES:
            raise ValueError(f"plan_source '{self.plan_source}' is not one of {PLAN_SOURCES}")
        self.robot = load_robot(robot_name)
        terrain, used = (), ()
        if scenario:
            loaded = load_scenario(scenario)
            terrain, used = loaded.terrain, loaded.sequence.effectors
        self.simulator = Simulator(self.robot, SimSettings(timestep=1.0 / physics_rate, terrain=terrain,
                                                           contact_effectors=link_effectors(self.robot, used)))
        mj = self.simulator.mj
        self.controller = TrackingController(self.robot, mj.effort_limit, mj.joint_damping,
                                             self.simulator.settings.armature, ControllerSettings.task_space())
        self.q_posture = self.robot.q_reference.copy()
        self.simulator.reset(self.q_posture)
        self.sequence: ContactSequence | None = None  # the newest received, and its start [s]
        self.start_s = 0.0
        self.plan: PlanReference | None = None  # the plan tracked (its own sequence), and its start [s]
        self.plan_start_s = 0.0
        self.torque = np.zeros(len(mj.joint_names))
        self.pushes_received = 0
        self.trajectories_received = 0
        self.trajectory_messages = 0
        self.log: RunLog | None = RunLog() if keep_log else None
        self.fell = False
        self._initial_height = self.simulator.measure().centroidal.com[2]
        self.joint_publisher = self.create_publisher(JointState, "joint_states", QOS_STREAM)
        self.base_publisher = self.create_publisher(PoseStamped, TOPIC_BASE, QOS_STREAM)
        self.measured_publisher = self.create_publisher(CentroidalStateMsg, TOPIC_MEASURED, QOS_STREAM)
        self.clock_publisher = self.create_publisher(Clock, "/clock", QOS_STREAM)
        self.status_publisher = self.create_publisher(SolverStatus, TOPIC_STATUS, QOS_STREAM)
        self._fall_reported = False
        self._slow_reported_plan = 0  # the plan id whose run was reported slower than real time
        self._window: tuple[float, float] | None = None  # (wall [s], sim time [s]) at the window's start
        self._timer_driven = use_timer
        self._horizon_s = 0.0  # stamp of the tracked plan's newest horizon [s]
        self._lead_s = self.planner_lead  # the physics' allowed lead [s]: planner_lead, grown after a wait ran out
        self._waiting_since: float | None = None  # wall time [s] at which the physics began to wait for the LPG
        self._released_anchor: float | None = None  # the anchor whose wait ran out: run on until the next
        self.create_subscription(ContactSequenceMsg, TOPIC_SEQUENCE, self._on_sequence, QOS_LATCHED)
        self.create_subscription(CentroidalTrajectoryMsg, TOPIC_TRAJECTORY, self._on_trajectory, QOS_STREAM)
        self.create_subscription(WrenchStamped, TOPIC_PUSH, self._on_push, QOS_STREAM)
        if use_timer:
            self.create_timer(self.publish_period, lambda: self.advance(self.publish_period))
        self.get_logger().info(f"{robot_name} at {physics_rate:.0f} Hz, publishing at "
                               f"{1 / self.publish_period:.0f} Hz, plan source {self.plan_source}, "
                               f"{len(terrain)} terrain boxes")

    @property
    def time_s(self) -> float:
        """Simulation time [s]."""
        return self.simulator.time

    def _on_sequence(self, msg: ContactSequenceMsg) -> None:
        sequence, start_s = sequence_from_msg(msg)
        if sequence.robot != self.robot.config.name:
            self.get_logger().error(f"sequence for robot '{sequence.robot}' ignored (simulating "
                                    f"'{self.robot.config.name}')")
            return
        if self.sequence is None and self.time_s == 0.0:
            # Nothing has moved yet: stand on the plan's first placements.
            self.q_posture = initial_configuration(self.robot, sequence)
            self.simulator.reset(self.q_posture)
            self._initial_height = self.simulator.measure().centroidal.com[2]
        self.sequence, self.start_s = sequence, start_s
        if self.plan_source == "quasi_static":
            trajectory = quasi_static_reference(self.robot, sequence)
            self.plan, self.plan_start_s = PlanReference(self.robot, sequence, trajectory,
                                                         posture=self.q_posture), start_s
        # plan_source topic: the running plan stays tracked until the LPG's first horizon of this one
        # (the LPG switches at its first tick at or after the start; letting go earlier drops the robot)
        self.get_logger().info(f"plan {sequence.plan_id}: {len(sequence.phases)} phases from t = {start_s:.3f} s")

    def _on_trajectory(self, msg: CentroidalTrajectoryMsg) -> None:
        self.trajectory_messages += 1  # every message, taken or not (the stepped runner waits for them)
        if self.sequence is None or not msg.knots:
            return
        if msg.plan_id == self.sequence.plan_id:
            trajectory = trajectory_from_msg(msg, self.start_s, self.robot.mass)
            if self.plan is None or self.plan.sequence is not self.sequence:
                self.plan, self.plan_start_s = PlanReference(self.robot, self.sequence, trajectory,
                                                             posture=self.q_posture), self.start_s
                self._horizon_s = self.start_s + float(trajectory.times[0])
            else:
                self.plan.replace_trajectory(trajectory)
        elif self.plan is not None and msg.plan_id == self.plan.sequence.plan_id:
            # the LPG still runs the tracked plan until the newer one starts
            self.plan.replace_trajectory(trajectory_from_msg(msg, self.plan_start_s, self.robot.mass))
        else:
            return
        stamp = self.plan_start_s + float(self.plan.trajectory.times[0])
        if stamp > self._horizon_s:
            if self._released_anchor is not None and self._released_anchor == self._horizon_s:
                # the previous horizon's wait ran out: the lead may be shorter than the LPG's period (a
                # lowered rate); grow it to twice this spacing, at most doubling it per wait that ran out
                self._lead_s = max(self._lead_s, min(2.0 * (stamp - self._horizon_s), 2.0 * self._lead_s))
            self._horizon_s = stamp
        self.trajectories_received += 1

    def _on_push(self, msg: WrenchStamped) -> None:
        push = Push(xyz_of(msg.wrench.force), self.time_s, self.push_duration, xyz_of(msg.wrench.torque))
        self.simulator.push(push)
        self.pushes_received += 1
        self.get_logger().info(f"push {push.force_world.tolist()} N for {push.duration} s at t = {self.time_s:.3f} s")

    def _reference(self, measured: MeasuredState) -> WholeBodyReference:
        if self.plan is not None:
            plan_time = float(np.clip(measured.time - self.plan_start_s, 0.0, self.plan.sequence.duration))
            return self.plan.at(plan_time)
        contacts = link_effectors(self.robot)  # feet, not the hands a scenario may use
        nv = self.robot.model.nv
        hold = CentroidalState(measured.time, self.robot.com(self.q_posture), np.zeros(3), np.zeros(3),
                               np.zeros(3), np.zeros(3))
        return WholeBodyReference(measured.time, self.q_posture, np.zeros(nv), np.zeros(nv), contacts,
                                  standing_forces(self.robot, self.q_posture, contacts), hold)

    def advance(self, duration_s: float) -> MeasuredState:
        """Simulate ``duration_s`` [s] (whole physics steps), then publish
        (with ``wait_for_sequence`` and no sequence yet, or while waiting for
        the LPG: only ``/clock``)."""
        if self.wait_for_sequence and self.sequence is None:
            self.publish_clock()  # the followers' clock exists, at 0, while nothing moves
            return self.simulator.measure()
        if self._waits_for_planner():
            # /clock is best effort: a follower that missed the last one (a starved lpg) gets it again
            self.publish_clock()
            return self.simulator.measure()
        steps = max(1, int(round(duration_s / self.simulator.timestep)))
        for _ in range(steps):
            measured = self.simulator.measure()
            reference = self._reference(measured)
            output = self.controller.compute(measured.q, measured.v, reference)
            self.torque = output.torque
            self.fell = self.fell or fallen(measured, self._initial_height)
            if self.log is not None:
                self._record(measured, reference, output.saturated)
            self.simulator.step(output.torque)
        measured = self.simulator.measure()
        self.publish(measured)
        self._report(measured)
        return measured

    def _planner_anchor(self) -> float | None:
        """The time [s] the physics may lead by ``planner_lead``: the newest
        horizon's of the running plan, or the start of a due plan with no
        horizon yet; None when no plan from the LPG is due."""
        if self.plan_source != "topic" or self.sequence is None:
            return None
        if (self.plan is None or self.plan.sequence is not self.sequence) and self.time_s >= self.start_s:
            return self.start_s
        if self.plan is not None and self.time_s - self.plan_start_s < self.plan.sequence.duration:
            return self._horizon_s
        return None

    def _waits_for_planner(self) -> bool:
        """True when the next physics period would lead the LPG by more than
        ``planner_lead`` (and the wait has not run out)."""
        anchor = self._planner_anchor() if self.planner_lead > 0 and self._timer_driven else None
        # Not twice the spacing of the last two horizons: a slow LPG ticks late, at the clock the physics
        # holds, so that spacing is the lead itself and the lead doubled on every slow solve (a starved lpg
        # let the physics run 1.7 s ahead of the horizon it tracked)
        lead = self._lead_s
        if (anchor is None or anchor == self._released_anchor
                or self.time_s + self.publish_period <= anchor + lead + 1e-9):
            self._waiting_since = None
            return False
        now = time.monotonic()
        if self._waiting_since is None:
            self._waiting_since = now
        if now - self._waiting_since < self.planner_wait:
            return True
        self._released_anchor, self._waiting_since = anchor, None
        self._status(SolverStatus.WARN, "planner_late",
                     f"no LPG horizon newer than t = {anchor:.3f} s after {self.planner_wait:g} s of wall time "
                     f"at t = {self.time_s:.3f} s: the physics runs on until the next one")
        return False

    def _status(self, level: int, reason: str, text: str) -> None:
        """One ``lpg/status`` from this node about the tracked plan, and the same line in its log."""
        if level == SolverStatus.ERROR:  # one severity per call site: rclpy refuses a change
            self.get_logger().error(text)
        else:
            self.get_logger().warning(text)
        plan_id = self.plan.sequence.plan_id if self.plan is not None else 0
        fields = {}
        if self.plan is not None:
            fields = dict(plan_time=self.time_s - self.plan_start_s, plan_duration=self.plan.sequence.duration)
        self.status_publisher.publish(status_msg(SOURCE, self.time_s, level, plan_id=plan_id,
                                                 active_plan_id=plan_id, error_reason=reason, message=text,
                                                 **fields))

    def _report(self, measured: MeasuredState) -> None:
        """Say once that the robot fell, and once per plan that the physics
        (timer-driven) runs slower than the wall clock."""
        if self.fell and not self._fall_reported:
            self._fall_reported = True
            self._status(SolverStatus.ERROR, "fell",
                         f"the robot fell at t = {measured.time:.3f} s: CoM z {measured.centroidal.com[2]:.3f} m "
                         f"(a fall: below {FALL_HEIGHT_RATIO:g} x {self._initial_height:.3f} m, or the base "
                         f"tilted over {FALL_TILT:g} rad)")
        if not self._timer_driven:
            return  # its owner sets the pace
        now = time.monotonic()
        if self._window is None:
            self._window = (now, measured.time)
            return
        wall_s, sim_s = now - self._window[0], measured.time - self._window[1]
        if wall_s < REAL_TIME_WINDOW_S:
            return
        self._window = (now, measured.time)
        plan = self.plan
        running = plan is not None and measured.time - self.plan_start_s < plan.sequence.duration
        factor = sim_s / wall_s
        if running and factor < REAL_TIME_WARN and self._slow_reported_plan != plan.sequence.plan_id:
            self._slow_reported_plan = plan.sequence.plan_id
            self._status(SolverStatus.WARN, "slower_than_real_time",
                         f"physics at {factor:.2f} x real time over the last {wall_s:.1f} s: nodes on this "
                         "/clock run as slow (physics, controller and planner together do not keep up with the "
                         "wall clock)")

    def _record(self, measured: MeasuredState, reference: WholeBodyReference, saturated: bool) -> None:
        log = self.log
        positions = self.simulator.effector_positions()
        log.times.append(measured.time)
        log.com.append(measured.centroidal.com)
        log.com_velocity.append(measured.centroidal.com_velocity)
        # The reference being tracked is the LPG's latest horizon: the error
        # to it is the tracking error of the loop.
        log.com_planned.append(reference.centroidal.com)
        log.com_original.append(reference.centroidal.com)
        log.q.append(measured.q)
        log.v.append(measured.v)
        log.torque_saturated.append(saturated)
        for name, position in positions.items():
            if name not in log.effector_positions:
                log.contact_points[name] = self.robot.config.effectors[name].points_in_contact_frame
                log.effector_positions[name], log.in_contact[name], log.planned_contact[name] = [], [], []
            log.effector_positions[name].append(position)
            log.in_contact[name].append(name in measured.contact_wrenches)
            log.planned_contact[name].append(name in reference.contacts)
        if self.fell and not log.fell:
            log.fell, log.fall_time = True, measured.time

    def publish_clock(self) -> None:
        """Publish the simulation time on ``/clock``."""
        self.clock_publisher.publish(Clock(clock=time_to_msg(self.time_s)))

    def publish(self, measured: MeasuredState) -> None:
        """Publish one measurement (joint states, base pose, centroidal state, clock)."""
        stamp = time_to_msg(measured.time)
        joints = JointState(name=list(self.simulator.mj.joint_names), position=measured.q[7:].tolist(),
                            velocity=measured.v[6:].tolist(), effort=self.torque.tolist())
        joints.header.stamp = stamp
        self.joint_publisher.publish(joints)
        base = PoseStamped()
        base.header.stamp, base.header.frame_id = stamp, self.world_frame
        base.pose.position = point_msg(measured.q[:3])
        x, y, z, w = measured.q[3:7]
        base.pose.orientation.x, base.pose.orientation.y = float(x), float(y)
        base.pose.orientation.z, base.pose.orientation.w = float(z), float(w)
        self.base_publisher.publish(base)
        self.measured_publisher.publish(self._measured_msg(measured))
        self.publish_clock()

    def _measured_msg(self, measured: MeasuredState) -> CentroidalStateMsg:
        state = measured.centroidal
        msg = CentroidalStateMsg(plan_id=0 if self.sequence is None else int(self.sequence.plan_id),
                                 com=point_msg(state.com), com_velocity=vector_msg(state.com_velocity),
                                 com_acceleration=vector_msg(state.com_acceleration),
                                 angular_momentum=vector_msg(state.angular_momentum),
                                 angular_momentum_rate=vector_msg(state.angular_momentum_rate))
        msg.header.stamp = time_to_msg(measured.time)
        msg.header.frame_id = self.world_frame
        for effector, wrench in measured.contact_wrenches.items():
            contact = ContactForce(effector=effector)
            contact.wrench.force = vector_msg(wrench.force_world)
            contact.wrench.torque = vector_msg(wrench.torque_world)
            contact.points.append(ContactPointForce(position=point_msg(centre_of_pressure(wrench)),
                                                    force=vector_msg(wrench.force_world)))
            msg.contacts.append(contact)
        return msg


def centre_of_pressure(wrench: ContactWrench) -> np.ndarray:
    """Point of the sole plane (horizontal, through the frame origin) where
    the wrench's moment has no horizontal part [m]."""
    force, torque, origin = wrench.force_world, wrench.torque_world, wrench.position_world
    if force[2] <= 1e-9:
        return origin.copy()
    return origin + np.array([-torque[1] / force[2], torque[0] / force[2], 0.0])


def main(argv: list[str] | None = None) -> int:
    """``python -m wb_ik.sim.node [--robot talos] [--scenario NAME] [--plan-source topic]``"""
    from centroidal_lpg.nodes.process import spin_node

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="talos")
    parser.add_argument("--scenario", default="", help="scenario whose terrain boxes are built into the world")
    parser.add_argument("--plan-source", default="topic", choices=PLAN_SOURCES)
    parser.add_argument("--physics-rate", type=float, default=500.0)
    parser.add_argument("--publish-rate", type=float, default=100.0)
    parser.add_argument("--push-duration", type=float, default=0.1)
    parser.add_argument("--wait-for-sequence", action="store_true",
                        help="time stays at 0 until the first contact sequence (for nodes on this /clock)")
    parser.add_argument("--planner-lead", type=float, default=0.0,
                        help="longest lead of the physics over the LPG's newest horizon [s] (0: free-running)")
    parser.add_argument("--planner-wait", type=float, default=5.0,
                        help="longest wall time of one wait for the LPG [s]")
    args, ros_args = parser.parse_known_args(argv)
    return spin_node(SimNode, ros_args, {"robot": args.robot, "scenario": args.scenario, "plan_source": args.plan_source,
                                         "physics_rate": args.physics_rate, "publish_rate": args.publish_rate,
                                         "push_duration": args.push_duration,
                                         "wait_for_sequence": args.wait_for_sequence,
                                         "planner_lead": args.planner_lead, "planner_wait": args.planner_wait})


if __name__ == "__main__":
    sys.exit(main())
