"""Recorder: every topic, raw CDR, offered QoS and full schemas; readable by
rosbags' AnyReader and by the mcap reader; survives SIGKILL."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import yaml

from pipeline_fixtures import domain_id_for, lpg_msgs

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.executors import MultiThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from centroidal_lpg.bag.reader import read_messages, stream_mcap, topics
from centroidal_lpg.nodes.common import QOS_LATCHED, QOS_STREAM
from centroidal_lpg.nodes.recorder_node import RecorderNode

pytestmark = pytest.mark.ros


def records_on_disk(bag: Path, topic: str) -> int:
    """Complete messages of ``topic`` in a bag folder's MCAP files, also of a bag still being written."""
    return sum(r[0] == topic for path in bag.glob("*.mcap") for r in stream_mcap(path))


def wait_until(condition, timeout_s: float = 60.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.01)


@pytest.fixture()
def context():
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id_for(1))
    yield ctx
    ctx.try_shutdown()


def test_records_every_topic_raw_with_qos_and_schemas(tmp_path, context):
    source = rclpy.create_node("source", context=context)
    latched = source.create_publisher(lpg_msgs.ContactSequence, "contact_sequence", QOS_LATCHED)
    sequence = lpg_msgs.ContactSequence(plan_id=42, robot="talos", phases=[lpg_msgs.ContactPhase(
        duration=0.5, contacts=[lpg_msgs.ContactPatch(effector="left_sole")])])
    latched.publish(sequence)  # before the recorder exists: transient_local must still reach the bag
    status = source.create_publisher(lpg_msgs.SolverStatus, "lpg/status", QOS_STREAM)
    best_effort = source.create_publisher(JointState, "joint_states",
                                          QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
    diagnostics = source.create_publisher(DiagnosticArray, "/diagnostics", 10)
    recorder = RecorderNode(context=context, parameter_overrides=[
        Parameter("bag", value=str(tmp_path / "bag")), Parameter("discovery_period", value=0.05)])
    executor = MultiThreadedExecutor(context=context)
    for node in (source, recorder):
        executor.add_node(node)
    thread = threading.Thread(target=executor.spin, daemon=True)
    thread.start()
    try:
        wait_until(lambda: {"/lpg/status", "/joint_states", "/diagnostics", "/contact_sequence"}
                   <= set(recorder.counts))
        wait_until(lambda: status.get_subscription_count() > 0 and best_effort.get_subscription_count() > 0
                   and diagnostics.get_subscription_count() > 0)
        for k in range(30):
            status.publish(lpg_msgs.SolverStatus(plan_id=42, iterations=k, message=f"tick {k}"))
            diagnostics.publish(DiagnosticArray(status=[DiagnosticStatus(name="x", message=str(k))]))
        for k in range(5):
            best_effort.publish(JointState(name=["j"], position=[float(k)]))
        source.get_logger().warning("a line for /rosout")
        wait_until(lambda: recorder.counts.get("/lpg/status", 0) == 30
                   and recorder.counts.get("/diagnostics", 0) == 30
                   and recorder.counts.get("/contact_sequence", 0) == 1
                   and recorder.counts.get("/rosout", 0) >= 1)
        expected_hash = str(source.get_publishers_info_by_topic("/lpg/status")[0].topic_type_hash)
    finally:
        executor.shutdown()
        thread.join(timeout=5)
        recorder.destroy_node()
        source.destroy_node()
    bag = recorder.bag_path
    # rosbags
    info = {t.topic: t for t in topics(bag)}
    assert info["/lpg/status"].count == 30 and info["/contact_sequence"].count == 1
    assert "transient_local" in info["/contact_sequence"].qos and "best_effort" in info["/joint_states"].qos
    messages = read_messages(bag, ["/lpg/status", "/contact_sequence", "/rosout"])
    assert [m.iterations for _, m in messages["/lpg/status"]] == list(range(30))
    assert messages["/contact_sequence"][0][1].phases[0].contacts[0].effector == "left_sole"
    assert any("a line for /rosout" in m.msg for _, m in messages["/rosout"])
    # rosbag2 metadata: version 9, MCAP, type hash = what rclpy reports
    metadata = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert metadata["version"] == 9 and metadata["storage_identifier"] == "mcap"
    entry = {t["topic_metadata"]["name"]: t for t in metadata["topics_with_message_count"]}
    assert entry["/lpg/status"]["topic_metadata"]["type_description_hash"] == expected_hash
    assert entry["/lpg/status"]["message_count"] == 30
    # mcap: summary, statistics and full schemas (dependencies included)
    from mcap.reader import make_reader

    with open(next(bag.glob("*.mcap")), "rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        channels = {c.topic: c for c in summary.channels.values()}
        counts = summary.statistics.channel_message_counts
        assert counts[channels["/lpg/status"].id] == 30
        schema = summary.schemas[channels["/contact_sequence"].schema_id]
        assert schema.encoding == "ros2msg" and channels["/contact_sequence"].message_encoding == "cdr"
        text = schema.data.decode()
        assert "MSG: lpg_msgs/ContactPatch" in text and "MSG: geometry_msgs/Pose" in text
        assert sum(1 for _ in reader.iter_messages(topics=["/diagnostics"])) == 30


def test_killed_recorder_leaves_readable_chunks_and_a_restart_starts_a_new_bag(tmp_path, context):
    domain = domain_id_for(1)
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    command = [sys.executable, "-m", "centroidal_lpg.nodes.recorder_node", "--bag", str(tmp_path / "run"),
               "--flush-period", "0.05"]
    source = rclpy.create_node("source", context=context)
    publisher = source.create_publisher(lpg_msgs.SolverStatus, "lpg/status", QOS_STREAM)
    # another process may share the DDS domain by chance: tag our messages and count only those
    token = f"test-{os.getpid()}-{time.monotonic_ns()}"
    recorder = subprocess.Popen(command, env=env)
    try:
        wait_until(lambda: publisher.get_subscription_count() > 0, timeout_s=30)
        for k in range(50):
            publisher.publish(lpg_msgs.SolverStatus(iterations=k, source=token))
            time.sleep(0.002)
        # flushed every 0.05 s: all 50 reach the disk without the bag being closed
        wait_until(lambda: records_on_disk(tmp_path / "run", "/lpg/status") >= 50, timeout_s=60)
        recorder.send_signal(signal.SIGKILL)
        recorder.wait(timeout=10)
        first = tmp_path / "run"
        assert not (first / "metadata.yaml").exists()  # killed: no summary, no metadata
        from rosbags.typesys import Stores, get_typestore

        from centroidal_lpg.bag.definitions import ensure_type

        store = get_typestore(Stores.ROS2_JAZZY)
        ensure_type(store, "lpg_msgs/msg/SolverStatus")
        decoded = [store.deserialize_cdr(r[3], "lpg_msgs/msg/SolverStatus")
                   for r in stream_mcap(next(first.glob("*.mcap"))) if r[0] == "/lpg/status"]
        assert [m.iterations for m in decoded if m.source == token] == list(range(50))
        # repair: a closed bag with the same messages, QoS and type hash
        from centroidal_lpg.bag.repair import repair_bag

        repaired, copied = repair_bag(first)
        assert copied == len(list(stream_mcap(next(first.glob("*.mcap")))))
        assert [m.iterations for _, m in read_messages(repaired, ["/lpg/status"])["/lpg/status"]
                if m.source == token] == list(range(50))
        assert "reliable/volatile" in {t.topic: t for t in topics(repaired)}["/lpg/status"].qos
        metadata = yaml.safe_load((repaired / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        entry = {t["topic_metadata"]["name"]: t for t in metadata["topics_with_message_count"]}
        assert entry["/lpg/status"]["topic_metadata"]["type_description_hash"] == \
            str(source.get_publishers_info_by_topic("/lpg/status")[0].topic_type_hash)
        # restart: a new bag next to the old one, closed properly on SIGINT. A latched
        # topic reaches the new recorder however long DDS takes to match it.
        latched = source.create_publisher(lpg_msgs.SolverStatus, "restart_check", QOS_LATCHED)
        latched.publish(lpg_msgs.SolverStatus(iterations=99, source=token))
        recorder = subprocess.Popen(command, env=env)
        wait_until(lambda: (tmp_path / "run_2").is_dir(), timeout_s=30)
        wait_until(lambda: latched.get_subscription_count() > 0, timeout_s=60)
        # historical delivery waits for a DDS heartbeat (Fast DDS: every 3 s; CI saw > 4 s)
        wait_until(lambda: records_on_disk(tmp_path / "run_2", "/restart_check") >= 1, timeout_s=60)
        recorder.send_signal(signal.SIGINT)
        assert recorder.wait(timeout=20) == 0
        assert (tmp_path / "run_2" / "metadata.yaml").is_file()
        again = [m.iterations for _, m in read_messages(tmp_path / "run_2", ["/restart_check"])["/restart_check"]
                 if m.source == token]
        assert again == [99]
        assert len([r for r in stream_mcap(next(first.glob("*.mcap"))) if r[0] == "/lpg/status"]) \
            == len(decoded)  # the old bag was left alone
    finally:
        if recorder.poll() is None:
            recorder.kill()
        source.destroy_node()


def test_fresh_bag_path_never_reuses_a_folder(tmp_path):
    from centroidal_lpg.bag.writer import fresh_bag_path

    assert fresh_bag_path(tmp_path / "a") == tmp_path / "a"
    (tmp_path / "a").mkdir()
    assert fresh_bag_path(tmp_path / "a") == tmp_path / "a_2"
    (tmp_path / "a_2").mkdir()
    assert fresh_bag_path(Path(tmp_path / "a")) == tmp_path / "a_3"
