"""Reading bags back, ROS-free.

:func:`read_messages` decodes with rosbags' AnyReader, which takes every
type from the bag's own schemas (no ROS install needed). :func:`stream_mcap`
reads an MCAP file record by record with the ``mcap`` library, which also
works on the file a killed recorder left (no summary, no metadata.yaml).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator

from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore


@dataclass(frozen=True)
class TopicInfo:
    """One topic of a bag.

    Attributes:
        topic: Topic name.
        type_name: Message type.
        count: Messages.
        rate_hz: Mean rate between the first and the last message [Hz].
        qos: Offered QoS profiles as stored (durability / reliability names).
    """

    topic: str
    type_name: str
    count: int
    rate_hz: float
    qos: str


def topics(path: Path | str) -> list[TopicInfo]:
    """Topics, counts and rates of a bag."""
    infos = []
    with AnyReader([Path(path)], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for connection in sorted(reader.connections, key=lambda c: c.topic):
            stamps = [t for _, t, _ in reader.messages(connections=[connection])]
            span = (stamps[-1] - stamps[0]) * 1e-9 if len(stamps) > 1 else 0.0
            rate = (len(stamps) - 1) / span if span > 0 else 0.0
            profiles = getattr(connection.ext, "offered_qos_profiles", [])
            qos = ", ".join(sorted({f"{p.reliability.name.lower()}/{p.durability.name.lower()}"
                                    for p in profiles}))
            infos.append(TopicInfo(connection.topic, connection.msgtype, len(stamps), rate, qos))
    return infos


def read_messages(path: Path | str, wanted: list[str] | None = None) -> dict[str, list[tuple[int, Any]]]:
    """Decoded messages per topic: ``{topic: [(receive time [ns], msg), ...]}``.

    Args:
        path: Bag folder.
        wanted: Topics to decode (None: all).
    """
    out: dict[str, list[tuple[int, Any]]] = {}
    with AnyReader([Path(path)], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        connections = [c for c in reader.connections if wanted is None or c.topic in wanted]
        for connection, timestamp, data in reader.messages(connections=connections):
            out.setdefault(connection.topic, []).append(
                (timestamp, reader.deserialize(data, connection.msgtype)))
    return out


def raw_messages(path: Path | str) -> Iterator[tuple[str, str, int, bytes, list]]:
    """(topic, type, receive time [ns], CDR bytes, offered QoS) in time order."""
    with AnyReader([Path(path)], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for connection, timestamp, data in reader.messages():
            yield (connection.topic, connection.msgtype, timestamp, bytes(data),
                   list(getattr(connection.ext, "offered_qos_profiles", [])))


@dataclass(frozen=True)
class StreamedMessage:
    """One message of a streaming MCAP read.

    Attributes:
        topic: Channel topic.
        type_name: Schema name, e.g. ``lpg_msgs/msg/SolverStatus``.
        definition: Schema text (the full ``ros2msg`` definition).
        channel_metadata: Channel metadata (rosbag2 stores ``offered_qos_profiles``).
        log_time_ns: Receive time [ns].
        data: CDR bytes.
    """

    topic: str
    type_name: str
    definition: str
    channel_metadata: dict[str, str]
    log_time_ns: int
    data: bytes


def stream_mcap_messages(mcap_path: Path | str) -> Iterator[StreamedMessage]:
    """Every complete message of an MCAP file, also a truncated one (stops at the cut)."""
    from mcap.exceptions import McapError
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader

    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    with open(mcap_path, "rb") as stream:
        # Record by record: the summary a killed writer never wrote is not needed.
        records = StreamReader(stream, skip_magic=False, emit_chunks=False).records
        try:
            for record in records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message) and record.channel_id in channels:
                    channel = channels[record.channel_id]
                    schema = schemas.get(channel.schema_id)
                    yield StreamedMessage(channel.topic, schema.name if schema else "",
                                          schema.data.decode() if schema else "", dict(channel.metadata),
                                          record.log_time, bytes(record.data))
        except (McapError, EOFError, ValueError):
            return


def stream_mcap(mcap_path: Path | str) -> Iterator[tuple[str, str, int, bytes]]:
    """(topic, type, receive time [ns], CDR bytes) of every complete message
    of an MCAP file, also a truncated one."""
    for message in stream_mcap_messages(mcap_path):
        yield message.topic, message.type_name, message.log_time_ns, message.data
