"""Live view: a Foxglove WebSocket server that forwards raw ROS 2 messages, ROS-free.

:class:`LiveServer` wraps the ``foxglove-sdk`` server (the ``foxglove``
module): one channel per topic, message encoding ``cdr``, schema encoding
``ros2msg`` with the type's full concatenated definition, the same text the
bag's MCAP schemas hold (:mod:`centroidal_lpg.bag.definitions` + rosbags'
``generate_msgdef``, as :class:`~centroidal_lpg.bag.writer.BagWriter` gets
it). Messages go out as the CDR bytes they arrived in, stamped with their
receive time, so Foxglove decodes them exactly as it decodes a recorded bag.

The server speaks the Foxglove WebSocket protocol under the subprotocol
``foxglove.sdk.v1``. It keeps no history, except the last message of each
*latched* (transient_local) topic, which it sends again whenever a client
subscribes to that topic: the URDF, the static TF and the robot meshes are
published once at start-up, and a Foxglove that connects later still gets
them.
"""

from __future__ import annotations

import threading

import foxglove
from foxglove.websocket import ChannelView, Client, ServerListener

from ..bag.definitions import ensure_type, jazzy_typestore


class _LatchedReplay(ServerListener):
    """Sends a latched topic's last message when a client subscribes to it."""

    def __init__(self, server: LiveServer) -> None:
        self._server = server

    def on_subscribe(self, client: Client, channel: ChannelView) -> None:
        self._server._replay_latched(channel.topic)


class LiveServer:
    """A Foxglove WebSocket server for raw ROS 2 (CDR) messages.

    Thread-safe: :meth:`add_topic` and :meth:`log` may be called from any
    thread. Channels live in a context of their own, so several servers can
    run in one process.

    Attributes:
        host: Address the server is bound to (``127.0.0.1``: this machine only).
        port: TCP port it listens on (the one picked when 0 was asked for).
    """

    def __init__(self, host: str = "127.0.0.1", port: int = 0, name: str = "centroidal_lpg") -> None:
        """Start the server.

        Args:
            host: Address to bind to; ``0.0.0.0`` opens it to every network of the machine.
            port: TCP port [1, 65535], or 0 for any free port.
            name: Server name shown by Foxglove.

        Raises:
            RuntimeError: The port cannot be bound (already in use, bad address).
        """
        self._context = foxglove.Context()
        self._typestore = jazzy_typestore()
        self._channels: dict[str, foxglove.Channel] = {}
        self._latched: dict[str, tuple[int, bytes]] = {}
        self._latched_topics: set[str] = set()
        self._lock = threading.Lock()
        self._closed = False
        self._server = foxglove.start_server(name=name, host=host, port=port, context=self._context,
                                             server_listener=_LatchedReplay(self))
        self.host = host
        self.port = self._server.port

    @property
    def url(self) -> str:
        """``ws://host:port``, what to open in Foxglove."""
        return f"ws://{self.host}:{self.port}"

    def add_topic(self, topic: str, type_name: str, latched: bool = False) -> None:
        """Advertise ``topic`` (once) as a channel of ``type_name`` (``pkg/msg/Name``).

        Args:
            topic: ROS topic name, e.g. ``/tf``.
            type_name: Message type, e.g. ``tf2_msgs/msg/TFMessage``.
            latched: Keep the last message and send it to every new subscriber
                (for transient_local topics).

        Raises:
            KeyError: The type's definition cannot be found.
        """
        with self._lock:
            if self._closed or topic in self._channels:
                return
            ensure_type(self._typestore, type_name)
            definition, _ = self._typestore.generate_msgdef(type_name, ros_version=2)
            schema = foxglove.Schema(name=type_name, encoding="ros2msg", data=definition.encode())
            self._channels[topic] = foxglove.Channel(topic, schema=schema, message_encoding="cdr",
                                                     context=self._context)
            if latched:
                self._latched_topics.add(topic)

    def log(self, topic: str, log_time_ns: int, data: bytes) -> None:
        """Send one serialized message (CDR) of an added topic, received at ``log_time_ns`` [ns].

        Goes to the clients subscribed to ``topic``; ignored once closed.
        """
        with self._lock:
            if self._closed:
                return
            if topic in self._latched_topics:
                self._latched[topic] = (log_time_ns, data)
            self._channels[topic].log(data, log_time=log_time_ns)

    def _replay_latched(self, topic: str) -> None:
        # Under the lock, so that a newer message logged meanwhile cannot be overtaken by
        # this older one. It reaches every subscriber of the topic: the SDK addresses
        # sinks, not clients, and a latched message received twice is harmless.
        with self._lock:
            if not self._closed and topic in self._latched:
                log_time_ns, data = self._latched[topic]
                self._channels[topic].log(data, log_time=log_time_ns)

    def close(self) -> None:
        """Stop the server (clients are disconnected) and close the channels; idempotent."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
        # Outside the lock: stopping waits for the server's tasks, and one of them may be
        # waiting for the lock in _replay_latched.
        self._server.stop()
        for channel in self._channels.values():
            channel.close()
