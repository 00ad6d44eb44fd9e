"""Turn what a killed recorder left (an MCAP file without summary, a bag
folder without ``metadata.yaml``) into a closed rosbag2 bag, ROS-free."""

from __future__ import annotations

from pathlib import Path

import yaml
from rosbags.interfaces import Connection, Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_types_from_msg

from .definitions import jazzy_typestore
from .reader import stream_mcap_messages
from .writer import fresh_bag_path


def qos_from_metadata(text: str) -> list[Qos]:
    """rosbags QoS profiles of a rosbag2 ``offered_qos_profiles`` YAML string."""
    profiles = []
    for item in yaml.safe_load(text) or []:
        def duration(key: str) -> QosTime:
            value = item.get(key, {"sec": 0, "nsec": 0})
            return QosTime(sec=int(value["sec"]), nsec=int(value["nsec"]))
        profiles.append(Qos(
            history=QosHistory[str(item.get("history", "unknown")).upper()], depth=int(item.get("depth", 0)),
            reliability=QosReliability[str(item.get("reliability", "unknown")).upper()],
            durability=QosDurability[str(item.get("durability", "unknown")).upper()],
            deadline=duration("deadline"), lifespan=duration("lifespan"),
            liveliness=QosLiveliness[str(item.get("liveliness", "unknown")).upper()],
            liveliness_lease_duration=duration("liveliness_lease_duration"),
            avoid_ros_namespace_conventions=bool(item.get("avoid_ros_namespace_conventions", False))))
    return profiles


def repair_bag(bag: Path | str, out: Path | str | None = None) -> tuple[Path, int]:
    """Copy every complete message of ``bag``'s MCAP files into a new closed bag.

    Args:
        bag: Folder a killed recorder left.
        out: New bag folder (default ``<bag>_repaired``, never overwritten).

    Returns:
        The new bag's path and the number of messages copied.
    """
    bag = Path(bag)
    out = fresh_bag_path(Path(out) if out else bag.with_name(bag.name + "_repaired"))
    typestore = jazzy_typestore()
    writer = Writer(out, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    connections: dict[str, Connection] = {}
    count = 0
    try:
        for path in sorted(bag.glob("*.mcap")):
            for message in stream_mcap_messages(path):
                if message.topic not in connections:
                    typestore.register(get_types_from_msg(message.definition, message.type_name))
                    connections[message.topic] = writer.add_connection(
                        message.topic, message.type_name, msgdef=message.definition,
                        rihs01=typestore.hash_rihs01(message.type_name),
                        offered_qos_profiles=qos_from_metadata(message.channel_metadata.get(
                            "offered_qos_profiles", "")))
                writer.write(connections[message.topic], message.log_time_ns, message.data)
                count += 1
    finally:
        writer.close()
    return out, count
