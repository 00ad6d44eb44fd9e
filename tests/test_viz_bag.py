"""Scene bags: what Foxglove needs is there, decodes, and agrees with Pinocchio."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from centroidal_lpg.robot import load_robot
from centroidal_lpg.viz.bag import read_scene_bag
from centroidal_lpg.viz.kinematics import q_from_joint_state
from centroidal_lpg.viz.markers import MarkerAction, MarkerType
from viz_fixtures import assert_tf_matches_joint_states, write_test_bag

REPO = Path(__file__).resolve().parents[1]
# The module's bag (a 1.5 s IK motion with meshes) took 184 s of make test-quick at load 6 (2026-12-18).
pytestmark = pytest.mark.slow
FOXGLOVE_TOPICS = ("/robot_description", "/tf", "/tf_static", "/markers/contacts", "/markers/com",
                   "/markers/forces", "/markers/robot", "/markers/terrain")


@pytest.fixture(scope="module")
def talos_bag(tmp_path_factory):
    return write_test_bag(tmp_path_factory.mktemp("viz") / "run", "flat_walk", 1.5)


def test_bag_holds_foxglove_topics_and_every_message_decodes(talos_bag):
    from rosbags.highlevel import AnyReader

    path, times, _, _ = talos_bag
    with AnyReader([path]) as reader:
        topics = {c.topic: c.msgtype for c in reader.connections}
        for topic in FOXGLOVE_TOPICS:
            assert topic in topics, topic
        assert topics["/tf"] == topics["/tf_static"] == "tf2_msgs/msg/TFMessage"
        assert topics["/robot_description"] == "std_msgs/msg/String"
        counts: dict[str, int] = {}
        for connection, _, data in reader.messages():
            reader.deserialize(data, connection.msgtype)
            counts[connection.topic] = counts.get(connection.topic, 0) + 1
    assert counts["/tf"] == len(times)
    assert counts["/robot_description"] == counts["/tf_static"] == 1
    assert counts["/markers/forces"] >= 1.5 / 0.05


def test_latched_topics_and_type_hashes_in_metadata(talos_bag):
    from rosbags.typesys import Stores, get_typestore

    path, _, _, _ = talos_bag
    metadata = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    topics = {t["topic_metadata"]["name"]: t["topic_metadata"] for t in metadata["topics_with_message_count"]}
    jazzy = get_typestore(Stores.ROS2_JAZZY)
    assert topics["/tf"]["type_description_hash"] == jazzy.hash_rihs01("tf2_msgs/msg/TFMessage")
    for topic in ("/robot_description", "/tf_static", "/markers/robot"):
        assert "transient_local" in str(topics[topic]["offered_qos_profiles"]).lower(), topic


def test_built_tf2_msgs_has_the_upstream_type_hash():
    from rosbags.typesys import Stores, get_typestore

    description = REPO / "ros2_ws" / "install" / "tf2_msgs" / "share" / "tf2_msgs" / "msg" / "TFMessage.json"
    if not description.is_file():
        pytest.skip("ros2_ws not built (make setup builds it)")
    hashes = json.loads(description.read_text())["type_hashes"]
    ours = next(h["hash_string"] for h in hashes if h["type_name"] == "tf2_msgs/msg/TFMessage")
    assert ours == get_typestore(Stores.ROS2_JAZZY).hash_rihs01("tf2_msgs/msg/TFMessage")


def test_tf_matches_pinocchio_forward_kinematics_of_recorded_joint_states(talos_bag):
    path, times, q_written, _ = talos_bag
    robot = load_robot("talos")
    scene = read_scene_bag(path)
    assert len(scene.joint_states) == len(scene.base_poses) == len(scene.tf) == len(times)
    # The recorded joint states + base pose are the configurations written.
    for k, ((_, names, positions), (_, base_position, base_quaternion)) in enumerate(
            zip(scene.joint_states, scene.base_poses)):
        q = q_from_joint_state(robot.model, names, positions, base_position, base_quaternion, robot.q_reference)
        np.testing.assert_allclose(q, q_written[k], rtol=0.0, atol=1e-12)
    assert assert_tf_matches_joint_states(scene, robot) == len(times)


def test_marker_content_read_back(talos_bag):
    path, _, q, reference = talos_bag
    robot = load_robot("talos")
    scene = read_scene_bag(path)
    (_, robot_markers), = scene.markers["markers/robot"]
    assert robot_markers and all(m.frame_locked and m.type == MarkerType.TRIANGLE_LIST for m in robot_markers)
    for time, markers in scene.markers["markers/com"]:
        assert markers[0].action == MarkerAction.DELETEALL
    # The realised CoM sphere is Pinocchio's CoM of the configuration at that stamp.
    time0, com0 = scene.markers["markers/com"][0]
    realised = next(m for m in com0 if m.ns == "realised" and m.type == MarkerType.SPHERE)
    np.testing.assert_allclose(realised.position, robot.com(q[0]), rtol=0.0, atol=1e-12)
    # Arrows at 1000 N/m: their sum is the reference's total contact force
    # at that instant (double support at t = 0: 8 contact points).
    start = scene.times[0]
    for k, (time, forces) in enumerate(scene.markers["markers/forces"]):
        arrows = [m for m in forces if m.type == MarkerType.ARROW and m.action == MarkerAction.ADD]
        if k == 0:
            assert len(arrows) == 8
        total = sum((m.points[1] - m.points[0]) * 1000.0 for m in arrows)
        expected = sum(f.sum(axis=0) for f in reference.state_at(time - start).contact_forces.values())
        np.testing.assert_allclose(total, expected, atol=1e-6 * robot.mass * 9.81)


def test_mcap_library_reads_the_bag(talos_bag):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    path, times, _, _ = talos_bag
    (mcap_file,) = path.glob("*.mcap")
    with mcap_file.open("rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        schemas = {s.name for s in summary.schemas.values()}
        assert {"tf2_msgs/msg/TFMessage", "visualization_msgs/msg/MarkerArray", "std_msgs/msg/String"} <= schemas
        decoded = sum(1 for _ in reader.iter_decoded_messages(topics=["/tf"]))
    assert decoded == len(times)
