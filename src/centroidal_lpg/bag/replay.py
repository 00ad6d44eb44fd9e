"""Replay a bag onto its topics with the recorded timing and QoS (rclpy)."""

from __future__ import annotations

import time
from pathlib import Path

from rosbags.highlevel import AnyReader
from rosbags.interfaces import Qos, QosDurability
from rosbags.typesys import Stores, get_typestore

SKIPPED = ("/rosout", "/parameter_events", "/clock")
"""Topics rclpy itself publishes; replaying them would confuse the graph."""


def rclpy_qos(profiles: list[Qos]):
    """rclpy QoS that matches what the recorded publishers offered."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    if not profiles:
        return QoSProfile(depth=100)
    first = profiles[0]
    latched = first.durability == QosDurability.TRANSIENT_LOCAL
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1 if latched else 100,
                      reliability=ReliabilityPolicy(first.reliability.value),
                      durability=DurabilityPolicy(first.durability.value))


def replay(path: Path | str, rate: float = 1.0, topics: list[str] | None = None, node=None,
           match_wait_s: float = 1.0, log=print) -> int:
    """Publish every recorded message (raw CDR) at its recorded time offset.

    Args:
        path: Bag folder.
        rate: Speed factor (2 = twice as fast; 0 = as fast as possible).
        topics: Only these topics (default: all but :data:`SKIPPED`).
        node: An rclpy node to publish from (default: a new one).
        match_wait_s: Pause after creating the publishers so subscribers match [s].
        log: Where to print progress.

    Returns:
        Messages published.
    """
    import rclpy

    from ..nodes.common import default_ros_environment
    from ..nodes.recorder_node import message_class

    own = node is None
    if own:
        default_ros_environment()
        rclpy.init()
        node = rclpy.create_node("bag_replay")
    count = 0
    try:
        with AnyReader([Path(path)], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
            connections = [c for c in reader.connections
                           if (c.topic in topics if topics else c.topic not in SKIPPED)]
            publishers = {c.id: node.create_publisher(
                message_class(c.msgtype), c.topic,
                rclpy_qos(list(getattr(c.ext, "offered_qos_profiles", [])))) for c in connections}
            time.sleep(match_wait_s)
            start_wall, start_bag = None, None
            for connection, stamp, data in reader.messages(connections=connections):
                if start_wall is None:
                    start_wall, start_bag = time.monotonic(), stamp
                if rate > 0:
                    delay = (stamp - start_bag) * 1e-9 / rate - (time.monotonic() - start_wall)
                    if delay > 0:
                        time.sleep(delay)
                publishers[connection.id].publish(bytes(data))
                count += 1
        log(f"replayed {count} messages on {len(connections)} topics")
    finally:
        if own:
            node.destroy_node()
            rclpy.try_shutdown()
    return count
