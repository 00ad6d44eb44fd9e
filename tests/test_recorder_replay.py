"""Replay: a bag's messages come back on their topics, byte for byte, with
the recorded spacing and the recorded QoS (transient_local stays latched)."""

from __future__ import annotations

import threading
import time

import pytest

from pipeline_fixtures import domain_id_for, lpg_msgs

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy
from rclpy.serialization import serialize_message
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

from centroidal_lpg.bag.replay import replay
from centroidal_lpg.bag.writer import BagWriter
from centroidal_lpg.nodes.common import QOS_LATCHED, QOS_STREAM

pytestmark = pytest.mark.ros
INFINITE = QosTime(sec=0x7FFFFFFF, nsec=0xFFFFFFFF)


def qos(durability: QosDurability) -> Qos:
    return Qos(history=QosHistory.KEEP_LAST, depth=1, reliability=QosReliability.RELIABLE, durability=durability,
               deadline=INFINITE, lifespan=INFINITE, liveliness=QosLiveliness.AUTOMATIC,
               liveliness_lease_duration=INFINITE, avoid_ros_namespace_conventions=False)


def test_replay_republishes_bytes_with_recorded_timing_and_qos(tmp_path):
    writer = BagWriter(tmp_path / "bag")
    writer.add_topic("/lpg/status", "lpg_msgs/msg/SolverStatus", [qos(QosDurability.VOLATILE)])
    writer.add_topic("/contact_sequence", "lpg_msgs/msg/ContactSequence", [qos(QosDurability.TRANSIENT_LOCAL)])
    payloads = [serialize_message(lpg_msgs.SolverStatus(iterations=k, message=f"tick {k}")) for k in range(20)]
    latched = serialize_message(lpg_msgs.ContactSequence(plan_id=5, robot="talos"))
    writer.write("/contact_sequence", 1_000_000_000, latched)
    for k, payload in enumerate(payloads):
        writer.write("/lpg/status", 1_000_000_000 + 20_000_000 * k, payload)  # 50 Hz
    writer.close()

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id_for(9))
    player = rclpy.create_node("player", context=context)
    listener = rclpy.create_node("listener", context=context)
    # (publisher's source timestamp [ns], bytes): the pacing is the player's, not the listener's executor's
    received: list[tuple[int, bytes]] = []
    listener.create_subscription(lpg_msgs.SolverStatus, "/lpg/status",
                                 lambda data, info: received.append((info["source_timestamp"], data)), QOS_STREAM,
                                 raw=True)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(listener)
    thread = threading.Thread(target=executor.spin, daemon=True)
    thread.start()
    try:
        assert replay(tmp_path / "bag", rate=1.0, node=player, match_wait_s=1.0, log=lambda _: None) == 21
        latched_qos = [p.qos_profile for p in player.get_publishers_info_by_topic("/contact_sequence")]
        # a subscriber that joins after the replay still gets the latched sequence
        late: list[bytes] = []
        listener.create_subscription(lpg_msgs.ContactSequence, "/contact_sequence", late.append, QOS_LATCHED,
                                     raw=True)
        deadline = time.monotonic() + 10
        while (len(received) < 20 or not late) and time.monotonic() < deadline:
            time.sleep(0.01)
    finally:
        executor.shutdown()
        thread.join(timeout=5)
        player.destroy_node()
        listener.destroy_node()
        context.try_shutdown()
    assert [data for _, data in received] == payloads
    span = (received[-1][0] - received[0][0]) * 1e-9
    # recorded span 0.38 s (19 x 20 ms); a few ms of jitter on the first publish, lag on a loaded machine
    assert 0.34 < span < 1.0
    assert latched_qos[0].durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert late == [latched]
