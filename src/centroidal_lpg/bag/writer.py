"""A crash-tolerant rosbag2 (version 9, MCAP storage) writer, ROS-free.

Wraps rosbags' :class:`~rosbags.rosbag2.Writer`: raw CDR bytes go in
unchanged, every type gets its full definition as an MCAP ``ros2msg``
schema, offered QoS profiles go into the metadata. rosbags only writes a
chunk when it reaches 1 MiB and the summary / ``metadata.yaml`` at close;
this writer closes the pending chunk every ``flush_period_s`` so that a
killed process leaves at most that much unwritten (what is on disk stays
readable by a streaming MCAP reader, see :mod:`centroidal_lpg.bag.reader`).
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from rosbags.interfaces import Connection, Qos
from rosbags.rosbag2 import StoragePlugin, Writer

from .definitions import ensure_type, jazzy_typestore


def fresh_bag_path(path: Path | str) -> Path:
    """``path`` if it does not exist yet, else ``path_2``, ``path_3``, ...

    A restarted recorder thus starts a new bag next to the old one instead
    of touching what a crashed run left.
    """
    path = Path(path)
    if not path.exists():
        return path
    index = 2
    while path.with_name(f"{path.name}_{index}").exists():
        index += 1
    return path.with_name(f"{path.name}_{index}")


@dataclass
class TopicStats:
    """What was written on one topic.

    Attributes:
        type_name: Message type, e.g. ``lpg_msgs/msg/SolverStatus``.
        count: Messages written.
        first_ns: Timestamp of the first message [ns].
        last_ns: Timestamp of the last message [ns].
    """

    type_name: str
    count: int = 0
    first_ns: int = 0
    last_ns: int = 0


@dataclass
class BagWriter:
    """Writes raw CDR messages into a rosbag2 MCAP bag.

    Attributes:
        path: Bag folder (created; must not exist).
        flush_period_s: Longest time a written message stays only in memory [s].
    """

    path: Path
    flush_period_s: float = 0.2
    stats: dict[str, TopicStats] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.path = Path(self.path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._typestore = jazzy_typestore()
        self._writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        self._connections: dict[str, Connection] = {}
        self._lock = threading.Lock()
        self._last_flush = time.monotonic()
        self._closed = False

    def add_topic(self, topic: str, type_name: str, offered_qos: list[Qos]) -> None:
        """Register a topic (once) with its type and its publishers' QoS.

        Raises:
            KeyError: The type's definition cannot be found.
        """
        with self._lock:
            if topic in self._connections:
                return
            ensure_type(self._typestore, type_name)
            self._connections[topic] = self._writer.add_connection(
                topic, type_name, typestore=self._typestore, offered_qos_profiles=offered_qos)
            self.stats[topic] = TopicStats(type_name)

    def counts(self) -> dict[str, int]:
        """Messages written per topic (a consistent copy)."""
        with self._lock:
            return {topic: stats.count for topic, stats in self.stats.items()}

    def write(self, topic: str, timestamp_ns: int, data: bytes) -> None:
        """Append one serialized message (CDR) received at ``timestamp_ns``."""
        with self._lock:
            if self._closed:
                return
            self._writer.write(self._connections[topic], timestamp_ns, data)
            stats = self.stats[topic]
            if stats.count == 0:
                stats.first_ns = timestamp_ns
            stats.count += 1
            stats.last_ns = timestamp_ns
            if time.monotonic() - self._last_flush >= self.flush_period_s:
                self._flush_locked()

    def flush(self) -> None:
        """Write the pending chunk to disk now."""
        with self._lock:
            if not self._closed:
                self._flush_locked()

    def _flush_locked(self) -> None:
        # rosbags' MCAP storage keeps the open chunk in memory; closing it
        # early trades a little index size for crash safety.
        storage = self._writer.storage
        if storage.chunk.bio.tell() > 0:
            storage.close_chunk()
        storage.bio.flush()
        self._last_flush = time.monotonic()

    def close(self) -> None:
        """Write the summary, statistics and ``metadata.yaml``."""
        with self._lock:
            if not self._closed:
                self._closed = True
                self._writer.close()

    @property
    def mcap_paths(self) -> list[Path]:
        """The bag's MCAP files."""
        return sorted(self.path.glob("*.mcap"))
