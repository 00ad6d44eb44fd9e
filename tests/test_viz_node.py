"""The viz node in-process: latched description and static TF, /tf that
matches Pinocchio, markers from the sequence and the reference."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

pytest.importorskip("rclpy")
pytest.importorskip("tf2_msgs.msg", reason="ros2_ws not built (make setup builds tf2_msgs)")
pytest.importorskip("lpg_msgs.msg", reason="ros2_ws not built (make setup builds lpg_msgs)")

from centroidal_lpg.viz.bag import compose_tf  # noqa: E402
from centroidal_lpg.viz.kinematics import LinkKinematics, transform_from_pose  # noqa: E402
from viz_fixtures import scenario_motion  # noqa: E402

pytestmark = pytest.mark.ros


def test_viz_node_publishes_a_consistent_scene(ros):
    from geometry_msgs.msg import PoseStamped
    from lpg_msgs.msg import CentroidalState as CentroidalStateMsg
    from lpg_msgs.msg import ContactSequence as ContactSequenceMsg
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String
    from tf2_msgs.msg import TFMessage
    from visualization_msgs.msg import MarkerArray

    from centroidal_lpg.nodes.common import QOS_LATCHED, QOS_STREAM
    from centroidal_lpg.nodes.conversions import contact_points_world, sequence_to_msg, state_to_msg, time_to_msg
    from centroidal_lpg.nodes.viz_node import VizNode
    from centroidal_lpg.viz.kinematics import actuated_joint_names, joint_positions_from_q

    robot, scenario, times, q, reference = scenario_motion("flat_walk", 0.3)
    sequence = scenario.sequence
    start_s = 5.0
    # marker_period 0: one marker array per joint state.
    viz = ros.add(VizNode(context=ros.context, parameter_overrides=[Parameter("marker_period", value=0.0)]))
    probe = ros.node("probe")
    received: dict[str, list] = {}

    def keep(topic):
        return lambda msg: received.setdefault(topic, []).append(msg)

    for topic, kind, qos in (("/robot_description", String, QOS_LATCHED), ("/tf_static", TFMessage, QOS_LATCHED),
                             ("/tf", TFMessage, QOS_STREAM), ("markers/robot", MarkerArray, QOS_LATCHED),
                             ("markers/contacts", MarkerArray, QOS_STREAM),
                             ("markers/com", MarkerArray, QOS_STREAM),
                             ("markers/forces", MarkerArray, QOS_STREAM)):
        probe.create_subscription(kind, topic, keep(topic), qos)
    sequence_pub = probe.create_publisher(ContactSequenceMsg, "contact_sequence", QOS_LATCHED)
    joint_pub = probe.create_publisher(JointState, "joint_states", QOS_STREAM)
    base_pub = probe.create_publisher(PoseStamped, "ik/base_pose", QOS_STREAM)
    reference_pub = probe.create_publisher(CentroidalStateMsg, "centroidal_reference", QOS_STREAM)
    # Latched content reaches a subscriber that joined after it was sent.
    ros.spin_until(lambda: all(t in received for t in ("/robot_description", "/tf_static", "markers/robot")),
                   "the latched topics", 20.0)
    sequence_pub.publish(sequence_to_msg(sequence, start_s, "world"))
    ros.spin_until(lambda: viz.scene.sequence is not None, "the sequence", 20.0)
    names = list(actuated_joint_names(robot.model))
    for k, t in enumerate(times):
        stamp = time_to_msg(start_s + t)
        state = reference.state_at(t)
        reference_pub.publish(state_to_msg(state, start_s, 0, "world",
                                           contact_points_world(sequence, robot.config, t)))
        ros.spin_until(lambda: viz.references > k, f"reference {k}", 20.0)
        pose = PoseStamped()
        pose.header.stamp = stamp
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = (float(v) for v in q[k, :3])
        o = pose.pose.orientation
        o.x, o.y, o.z, o.w = (float(v) for v in q[k, 3:7])
        joints = JointState(name=names, position=joint_positions_from_q(robot.model, q[k]).tolist())
        joints.header.stamp = stamp
        # Base pose first for odd k: the node pairs by stamp, whatever the order.
        for msg, pub in ((pose, base_pub), (joints, joint_pub))[::1 if k % 2 else -1]:
            pub.publish(msg)
        ros.spin_until(lambda: len(received.get("/tf", [])) > k, f"/tf {k}", 20.0)
    ros.spin_until(lambda: all(len(received.get(t, [])) >= len(times) for t in
                               ("markers/contacts", "markers/com", "markers/forces")), "the markers", 20.0)
    ros.executor.spin_once(timeout_sec=0.2)

    assert "<robot" in received["/robot_description"][0].data
    kinematics = LinkKinematics(robot.model)
    static = {t.child_frame_id: (t.header.frame_id, _transform(t)) for t in received["/tf_static"][0].transforms}
    data = robot.model.createData()
    for k, message in enumerate(received["/tf"]):
        assert message.transforms[0].header.stamp.sec * 1e9 + message.transforms[0].header.stamp.nanosec \
            == pytest.approx((start_s + times[k]) * 1e9, abs=1)
        edges = dict(static)
        edges.update({t.child_frame_id: (t.header.frame_id, _transform(t)) for t in message.transforms})
        world = compose_tf(edges)
        pin.framesForwardKinematics(robot.model, data, q[k])
        for link, frame_id in kinematics.link_frame_ids.items():
            np.testing.assert_allclose(world[link], data.oMf[frame_id].homogeneous, rtol=0.0, atol=1e-9)
    assert len(received["markers/com"]) == len(times)
    forces = received["markers/forces"][0].markers
    arrows = [m for m in forces if m.ns == "forces"]
    assert len(arrows) == 8 and len([m for m in forces if m.ns == "friction_cones"]) == 8
    total = sum(np.array([[m.points[1].x - m.points[0].x, m.points[1].y - m.points[0].y,
                           m.points[1].z - m.points[0].z] for m in arrows])) * 1000.0
    expected = sum(f.sum(axis=0) for f in reference.state_at(times[0]).contact_forces.values())
    np.testing.assert_allclose(total, expected, atol=1e-6 * robot.mass * 9.81)


def _transform(transform_stamped) -> np.ndarray:
    t, r = transform_stamped.transform.translation, transform_stamped.transform.rotation
    return transform_from_pose(np.array([t.x, t.y, t.z]), np.array([r.x, r.y, r.z, r.w]))
