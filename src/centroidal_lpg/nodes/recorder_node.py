"""recorder node: every topic of the graph into one rosbag2 MCAP bag.

It subscribes to each topic that appears (the pipeline's, ``/rosout``,
``/diagnostics``, ``/tf``, markers, ...) with ``raw=True``, so the bag
holds the CDR bytes exactly as published, stamped with the recorder's clock
(sim time when ``use_sim_time`` is set). Subscription QoS follows the
publishers: reliable / transient_local only when every publisher offers it,
so a transient_local topic's last message is recorded even when the
recorder joins late. The publishers' QoS go into ``metadata.yaml``.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from pathlib import Path

from rcl_interfaces.msg import IntegerRange, ParameterDescriptor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

from ..bag.writer import BagWriter, fresh_bag_path
from ..viz.live import LiveServer


def _qos_time(duration) -> QosTime:
    nanoseconds = duration.nanoseconds
    # rclpy reports "infinite" as the largest int64; rosbag2 stores it as this pair.
    if nanoseconds >= 0x7FFFFFFFFFFFFFFF or nanoseconds < 0:
        return QosTime(sec=0x7FFFFFFF, nsec=0xFFFFFFFF)
    return QosTime(sec=nanoseconds // 1_000_000_000, nsec=nanoseconds % 1_000_000_000)


def rosbags_qos(profile: QoSProfile) -> Qos:
    """The rosbags form of an rclpy QoS profile (for metadata.yaml)."""
    return Qos(history=QosHistory(int(profile.history)), depth=int(profile.depth),
               reliability=QosReliability(int(profile.reliability)),
               durability=QosDurability(int(profile.durability)), deadline=_qos_time(profile.deadline),
               lifespan=_qos_time(profile.lifespan), liveliness=QosLiveliness(int(profile.liveliness)),
               liveliness_lease_duration=_qos_time(profile.liveliness_lease_duration),
               avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions))


def subscription_qos(offered: list[QoSProfile]) -> QoSProfile:
    """QoS that matches every offered profile and loses as little as possible."""
    reliable = all(p.reliability == ReliabilityPolicy.RELIABLE for p in offered)
    latched = all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in offered)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                      reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
                      liveliness=LivelinessPolicy.AUTOMATIC)


def message_class(type_name: str) -> type:
    """Python class of ``pkg/msg/Name``."""
    package, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{package}.{kind}"), name)


class RecorderNode(Node):
    """Records every topic into ``bag`` (a new folder; see :func:`fresh_bag_path`).

    Parameters (ROS):
        bag (str): Bag folder [bags/run].
        discovery_period (float): How often to look for new topics [s] (0 = only
            when :meth:`discover` is called).
        flush_period (float): Longest time a message stays only in memory [s].
        live_port (int): TCP port of the live view, a Foxglove WebSocket server that
            forwards every recorded message (0 = off).
        live_host (str): Address the live view binds to [127.0.0.1: this machine only].
        skip_topics (str[]): Topics never subscribed to [/contact_plan: the
            contact_sequence node must be its only subscriber, so that a
            publisher sending once on the first match reaches it; the plans
            are recorded from its copy, ``/contact_plan/received``].
    """

    def __init__(self, **node_options) -> None:
        super().__init__("recorder", **node_options)
        requested = Path(self.declare_parameter("bag", "bags/run").value)
        period = float(self.declare_parameter("discovery_period", 0.1).value)
        flush_period = float(self.declare_parameter("flush_period", 0.2).value)
        live_port = int(self.declare_parameter("live_port", 0, ParameterDescriptor(
            description="TCP port of the live view (Foxglove WebSocket server of every recorded topic); 0 = off",
            integer_range=[IntegerRange(from_value=0, to_value=65535, step=1)])).value)
        live_host = str(self.declare_parameter("live_host", "127.0.0.1", ParameterDescriptor(
            description="address the live view binds to; 127.0.0.1 = this machine only")).value)
        # Before the bag: a port already in use fails here without leaving an empty bag behind.
        self.live = LiveServer(live_host, live_port, name="recorder") if live_port else None
        self.writer = BagWriter(fresh_bag_path(requested), flush_period)
        self.bag_path = self.writer.path
        self._recorded: dict[str, object] = {}
        self._skipped: set[str] = set(self.declare_parameter("skip_topics", ["/contact_plan"]).value)
        self.get_logger().info(f"recording into {self.bag_path}")
        if self.live is not None:
            self.get_logger().info(f"live view (Foxglove) on {self.live.url}")
        self.discover()
        if period > 0:
            self.create_timer(period, self.discover)
        # Flush on a timer too: the last messages before a quiet spell (or a kill) reach the disk.
        self.create_timer(flush_period, self.writer.flush)

    def discover(self) -> list[str]:
        """Subscribe to the topics that appeared since the last call; returns them."""
        added = []
        for topic, types in self.get_topic_names_and_types():
            if topic in self._recorded or topic in self._skipped:
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            if not publishers:
                continue  # only subscribers so far: wait for a publisher's QoS
            type_name = types[0]
            try:
                cls = message_class(type_name)
                self.writer.add_topic(topic, type_name, [rosbags_qos(p.qos_profile) for p in publishers])
            except (ImportError, AttributeError, KeyError) as error:
                self._skipped.add(topic)
                self.get_logger().warning(f"not recording {topic} ({type_name}): {error}")
                continue
            qos = subscription_qos([p.qos_profile for p in publishers])
            if self.live is not None:
                latched = qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
                self.live.add_topic(topic, type_name, latched=latched)
            self._recorded[topic] = self.create_subscription(
                cls, topic, lambda data, name=topic: self._write(name, data), qos, raw=True)
            added.append(topic)
        return added

    def _write(self, topic: str, data: bytes) -> None:
        received_ns = self.get_clock().now().nanoseconds
        self.writer.write(topic, received_ns, data)
        if self.live is not None:
            self.live.log(topic, received_ns, data)

    @property
    def counts(self) -> dict[str, int]:
        """Messages recorded per topic."""
        return self.writer.counts()

    def close(self) -> None:
        """Finish the bag (summary, statistics, metadata.yaml) and stop the live view."""
        self.writer.close()
        if self.live is not None:
            self.live.close()

    def destroy_node(self) -> None:
        self.close()
        super().destroy_node()


def main(argv: list[str] | None = None) -> int:
    """Run the recorder alone: ``python -m centroidal_lpg.nodes.recorder_node --bag bags/x``."""
    from .process import spin_node

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bag", default="bags/run")
    parser.add_argument("--flush-period", type=float, default=0.2, help="[s]")
    parser.add_argument("--live-port", type=int, default=0,
                        help="serve every recorded message to Foxglove on ws://LIVE_HOST:LIVE_PORT (0 = off)")
    parser.add_argument("--live-host", default="127.0.0.1",
                        help="address of the live view (default: this machine only; 0.0.0.0 = every network)")
    args, ros_args = parser.parse_known_args(argv)
    return spin_node(RecorderNode, ros_args, {"bag": args.bag, "flush_period": args.flush_period,
                                              "live_port": args.live_port, "live_host": args.live_host})


if __name__ == "__main__":
    sys.exit(main())
