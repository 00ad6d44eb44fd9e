"""The sim node in-process: standing, it publishes consistent measurements
and recovers from a push taken from its topic; a sequence gives it a plan."""

from __future__ import annotations

import os
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
pytest.importorskip("lpg_msgs.msg", reason="ros2_ws not built (make setup builds lpg_msgs)")

from pipeline_fixtures import domain_id_for  # noqa: E402

from centroidal_lpg.contacts import ContactPatch, Step, expand_steps  # noqa: E402
from centroidal_lpg.robot import load_robot  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def _spin_until(executor, condition, timeout_s: float = 20.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, "timed out"
        executor.spin_once(timeout_sec=0.02)


def _patch(effector: str, x: float, y: float) -> ContactPatch:
    return ContactPatch(effector, np.array([x, y, 0.0]), np.eye(3), 0.3)


def test_sim_node_publishes_takes_pushes_and_plans():
    from geometry_msgs.msg import PoseStamped, WrenchStamped
    from lpg_msgs.msg import CentroidalState as CentroidalStateMsg
    from lpg_msgs.msg import ContactSequence as ContactSequenceMsg
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    from centroidal_lpg.nodes.common import QOS_LATCHED, QOS_STREAM
    from centroidal_lpg.nodes.conversions import sequence_to_msg, time_from_msg, xyz_of
    from wb_ik.sim.node import SimNode

    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id_for(61))
    robot = load_robot("talos")
    sequence = expand_steps("talos", [_patch("left_sole", 0.0, 0.085), _patch("right_sole", 0.0, -0.085)],
                            [Step("right_sole", _patch("right_sole", 0.1, -0.085), 0.8, 1.0)], 1.0, 1.0, plan_id=7)
    try:
        sim = SimNode(context=context, parameter_overrides=[Parameter("use_timer", value=False),
                                                            Parameter("plan_source", value="quasi_static")])
        probe = rclpy.create_node("probe", context=context)
        received: dict[str, list] = {}

        def keep(topic):
            return lambda msg: received.setdefault(topic, []).append(msg)

        for topic, kind in (("joint_states", JointState), ("base_pose", PoseStamped),
                            ("centroidal_state_measured", CentroidalStateMsg), ("/clock", Clock)):
            probe.create_subscription(kind, topic, keep(topic), QOS_STREAM)
        sequence_pub = probe.create_publisher(ContactSequenceMsg, "contact_sequence", QOS_LATCHED)
        push_pub = probe.create_publisher(WrenchStamped, "push", QOS_STREAM)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(sim)
        executor.add_node(probe)
        # Standing (no plan yet): measurements are consistent.
        published = 0
        while sim.time_s < 0.5:
            sim.advance(0.05)
            published += 1
        _spin_until(executor, lambda: all(len(received.get(t, [])) >= published for t in
                                          ("joint_states", "base_pose", "centroidal_state_measured", "/clock")))
        joints = received["joint_states"][-1]
        assert len(joints.name) == robot.model.nv - 6 and np.all(np.isfinite(joints.position))
        assert np.all(np.abs(joints.effort) <= robot.model.effortLimit[6:] + 1e-9)
        measured = received["centroidal_state_measured"][-1]
        standing_com = robot.com(robot.q_reference)
        assert np.linalg.norm(xyz_of(measured.com) - standing_com) < 0.01
        assert {c.effector for c in measured.contacts} == {"left_sole", "right_sole"}
        weight = sum(c.wrench.force.z for c in measured.contacts)
        assert weight == pytest.approx(robot.mass * 9.81, rel=0.02)
        for contact in measured.contacts:  # the centre of pressure lies under the sole
            sole = robot.transform_effector_to_world(robot.q_reference, contact.effector)[:3, 3]
            cop = xyz_of(contact.points[0].position)
            assert abs(cop[0] - sole[0]) <= 0.1 + 1e-6 and abs(cop[1] - sole[1]) <= 0.065 + 1e-6
        pose = received["base_pose"][-1].pose.position
        assert abs(pose.z - robot.q_reference[2]) < 0.01
        stamps = [time_from_msg(m.clock) for m in received["/clock"]]
        assert np.all(np.diff(stamps) > 0) and stamps[-1] == pytest.approx(sim.time_s, abs=1e-9)

        push = WrenchStamped()
        push.wrench.force.y = 150.0
        push_pub.publish(push)
        _spin_until(executor, lambda: sim.pushes_received == 1)
        pushed = sim.advance(0.1)
        assert pushed.centroidal.com_velocity[1] > 0.02
        recovered = sim.advance(1.5)
        assert np.linalg.norm(recovered.centroidal.com_velocity) < 0.02
        assert np.linalg.norm(recovered.centroidal.com[:2] - standing_com[:2]) < 0.02

        # A sequence gives the node its stand-in plan (the walk itself:
        # test_sim_ros_closed_loop.py).
        sequence_pub.publish(sequence_to_msg(sequence, sim.time_s, "world"))
        _spin_until(executor, lambda: sim.sequence is not None)
        assert sim.sequence.plan_id == 7 and sim.plan is not None
        mid_swing = 0.5 * (sequence.start_times[1] + sequence.start_times[2])
        reference = sim.plan.at(mid_swing)
        assert reference.contacts == ("left_sole",) and set(reference.effector_targets) == {"right_sole"}
        sim.destroy_node()
        probe.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
