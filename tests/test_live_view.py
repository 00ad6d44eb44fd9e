"""Live view: the recorder's Foxglove WebSocket server forwards every
recorded topic (raw CDR, ros2msg schemas, receive times); read here by an
independent client (``websockets``) speaking the Foxglove WebSocket protocol."""

from __future__ import annotations

import json
import socket
import struct
import threading
import time

import pytest
from websockets.sync.client import ClientConnection, connect

from pipeline_fixtures import domain_id_for, lpg_msgs

import rclpy
from geometry_msgs.msg import Transform, TransformStamped, Vector3
from mcap.reader import make_reader
from rclpy.exceptions import InvalidParameterValueException
from rclpy.executors import MultiThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from rosbags.typesys import Stores, get_typestore
from tf2_msgs.msg import TFMessage

from centroidal_lpg.bag.writer import BagWriter
from centroidal_lpg.nodes.common import QOS_LATCHED, QOS_STREAM
from centroidal_lpg.nodes.recorder_node import RecorderNode
from centroidal_lpg.viz.live import LiveServer

pytestmark = [pytest.mark.ros]

# The Foxglove SDK's server accepts only this subprotocol (its websocket/handshake.rs).
SUBPROTOCOL = "foxglove.sdk.v1"
MESSAGE_DATA = 0x01  # server binary opcode: u8 opcode, u32 subscription id, u64 log time [ns], payload (LE)
FRAME_HEADER = struct.Struct("<BIQ")
TIMEOUT_S = 30.0


def open_client(port: int) -> ClientConnection:
    """A Foxglove WebSocket client of ws://127.0.0.1:port (no proxy: loopback only)."""
    client = connect(f"ws://127.0.0.1:{port}", subprotocols=[SUBPROTOCOL], proxy=None,
                     open_timeout=TIMEOUT_S, max_size=None)
    assert client.subprotocol == SUBPROTOCOL
    return client


def read_advertised(client: ClientConnection, topics: set[str], deadline: float) -> tuple[dict, dict[str, dict]]:
    """serverInfo and the advertised channels by topic, once ``topics`` are all advertised."""
    server_info, channels = None, {}
    while server_info is None or not topics <= set(channels):
        frame = client.recv(timeout=max(0.0, deadline - time.monotonic()))
        assert isinstance(frame, str), "a binary frame before any subscription"
        message = json.loads(frame)
        if message["op"] == "serverInfo":
            server_info = message
        elif message["op"] == "advertise":
            channels.update({channel["topic"]: channel for channel in message["channels"]})
    return server_info, channels


def subscribe(client: ClientConnection, subscriptions: dict[int, int]) -> None:
    """Subscribe ``{subscription id: channel id}``."""
    client.send(json.dumps({"op": "subscribe", "subscriptions": [
        {"id": sub, "channelId": channel} for sub, channel in subscriptions.items()]}))


def next_message_data(client: ClientConnection, timeout_s: float) -> tuple[int, int, bytes] | None:
    """(subscription id, log time [ns], payload) of the next message-data frame, None on timeout.

    Text frames (status, later advertisements) are skipped.
    """
    deadline = time.monotonic() + timeout_s
    while (left := deadline - time.monotonic()) > 0:
        try:
            frame = client.recv(timeout=left)
        except TimeoutError:
            return None
        if isinstance(frame, bytes):
            opcode, subscription, log_time = FRAME_HEADER.unpack_from(frame)
            assert opcode == MESSAGE_DATA
            return subscription, log_time, frame[FRAME_HEADER.size:]
    return None


def free_port() -> int:
    """A TCP port of 127.0.0.1 that nothing listens on right now."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def assert_port_closes(port: int, timeout_s: float = TIMEOUT_S) -> None:
    """Wait until nothing listens on 127.0.0.1:port any more (the SDK's stop() returns
    before its accept task has dropped the listening socket: a few ms)."""
    deadline = time.monotonic() + timeout_s
    while True:
        with socket.socket() as probe:
            try:
                probe.connect(("127.0.0.1", port))
            except ConnectionRefusedError:
                return
        assert time.monotonic() < deadline, f"port {port} still accepts connections"
        time.sleep(0.001)


def mcap_schema(bag_path, topic: str):
    """(schema, channel) of ``topic`` in a closed bag's MCAP file."""
    with open(next(bag_path.glob("*.mcap")), "rb") as stream:
        summary = make_reader(stream).get_summary()
    channel = next(c for c in summary.channels.values() if c.topic == topic)
    return summary.schemas[channel.schema_id], channel


def test_live_server_without_ros(tmp_path):
    typestore = get_typestore(Stores.ROS2_JAZZY)
    string = typestore.types["std_msgs/msg/String"]
    stamped = "geometry_msgs/msg/PoseStamped"

    def serialize(text: str) -> bytes:
        return bytes(typestore.serialize_cdr(string(data=text), "std_msgs/msg/String"))

    server = LiveServer(port=0)
    try:
        assert server.port > 0 and server.url == f"ws://127.0.0.1:{server.port}"
        server.add_topic("/chatter", "std_msgs/msg/String")
        server.add_topic("/pose", stamped)
        server.add_topic("/description", "std_msgs/msg/String", latched=True)
        with pytest.raises(KeyError):
            server.add_topic("/unknown", "no_such_msgs/msg/Nothing")
        # logged before any client exists: only the latched topic keeps it
        server.log("/chatter", 5, serialize("lost"))
        latched = serialize("<robot/>")
        server.log("/description", 7, latched)
        deadline = time.monotonic() + TIMEOUT_S
        with open_client(server.port) as client:
            info, channels = read_advertised(client, {"/chatter", "/pose", "/description"}, deadline)
            assert info["name"] == "centroidal_lpg" and "/unknown" not in channels
            # the schema is the definition the bag writer stores in MCAP, dependencies included
            writer = BagWriter(tmp_path / "bag")
            writer.add_topic("/pose", stamped, [])
            writer.close()
            schema, _ = mcap_schema(writer.path, "/pose")
            pose = channels["/pose"]
            assert (pose["encoding"], pose["schemaName"], pose["schemaEncoding"]) == ("cdr", stamped, "ros2msg")
            assert pose["schema"] == schema.data.decode() and schema.encoding == "ros2msg"
            assert "MSG: std_msgs/Header" in pose["schema"] and "MSG: geometry_msgs/Quaternion" in pose["schema"]
            subscribe(client, {1: channels["/chatter"]["id"], 2: channels["/description"]["id"]})
            # the latched message is sent to the new subscriber, with its receive time
            assert next_message_data(client, TIMEOUT_S) == (2, 7, latched)
            sent = {}
            received = None
            while received is None:
                assert time.monotonic() < deadline, "no message on /chatter"
                k = len(sent)
                sent[k] = serialize(f"hello {k}")
                server.log("/chatter", 1_000_000_000 + k, sent[k])
                received = next_message_data(client, 0.2)
            subscription, log_time, payload = received
            k = log_time - 1_000_000_000
            assert subscription == 1 and payload == sent[k]
            assert typestore.deserialize_cdr(payload, "std_msgs/msg/String").data == f"hello {k}"
    finally:
        server.close()
    server.close()  # idempotent
    server.log("/chatter", 9, b"ignored once closed")
    assert_port_closes(server.port)


@pytest.fixture()
def context():
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id_for(70))
    yield ctx
    ctx.try_shutdown()


def test_live_port_parameter(tmp_path, context):
    recorder = RecorderNode(context=context, parameter_overrides=[
        Parameter("bag", value=str(tmp_path / "off")), Parameter("discovery_period", value=0.0)])
    try:
        assert recorder.live is None  # default 0: off
        descriptor = recorder.describe_parameter("live_port")
        assert (descriptor.integer_range[0].from_value, descriptor.integer_range[0].to_value) == (0, 65535)
        assert recorder.get_parameter("live_host").value == "127.0.0.1"
    finally:
        recorder.destroy_node()
    with pytest.raises(InvalidParameterValueException):
        RecorderNode(context=context, parameter_overrides=[
            Parameter("bag", value=str(tmp_path / "bad")), Parameter("live_port", value=70000)])


def centroidal_state(k: int) -> lpg_msgs.CentroidalState:
    state = lpg_msgs.CentroidalState(plan_id=1000 + k)
    state.header.frame_id = "world"
    state.header.stamp.sec, state.header.stamp.nanosec = 3, 1000 * k
    state.com.x, state.com.y, state.com.z = 0.01 * k, -0.02, 0.87
    state.com_velocity.x = 0.1 + k
    state.angular_momentum.z = -0.5 * k
    state.contacts = [lpg_msgs.ContactForce(effector="left_sole")]
    state.contacts[0].wrench.force.z = 400.0 + k
    return state


def test_recorder_serves_recorded_topics_live(tmp_path, context):
    source = rclpy.create_node("live_source", context=context)
    static = source.create_publisher(TFMessage, "/tf_static", QOS_LATCHED)
    edge = TransformStamped(child_frame_id="left_sole_link", transform=Transform(translation=Vector3(z=-0.1)))
    edge.header.frame_id = "leg_left_6_link"
    static.publish(TFMessage(transforms=[edge]))  # before the recorder: reaches a late client all the same
    reference = source.create_publisher(lpg_msgs.CentroidalState, "centroidal_reference", QOS_STREAM)
    port = free_port()
    recorder = RecorderNode(context=context, parameter_overrides=[
        Parameter("bag", value=str(tmp_path / "bag")), Parameter("discovery_period", value=0.05),
        Parameter("live_port", value=port)])
    assert recorder.live.port == port
    executor = MultiThreadedExecutor(context=context)
    for node in (source, recorder):
        executor.add_node(node)
    thread = threading.Thread(target=executor.spin, daemon=True)
    thread.start()
    try:
        deadline = time.monotonic() + TIMEOUT_S
        while not (recorder.counts.get("/tf_static", 0) >= 1 and "/centroidal_reference" in recorder.counts
                   and reference.get_subscription_count() > 0):
            assert time.monotonic() < deadline, "the recorder did not discover the topics"
            time.sleep(0.01)
        with open_client(port) as client:
            info, channels = read_advertised(client, {"/tf_static", "/centroidal_reference"}, deadline)
            assert info["name"] == "recorder"
            assert info["capabilities"] == []  # read-only: no client publishing, services or parameters
            state_channel, tf_channel = channels["/centroidal_reference"], channels["/tf_static"]
            assert (state_channel["encoding"], state_channel["schemaName"], state_channel["schemaEncoding"]) \
                == ("cdr", "lpg_msgs/msg/CentroidalState", "ros2msg")
            assert "MSG: lpg_msgs/ContactForce" in state_channel["schema"]
            assert (tf_channel["schemaName"], tf_channel["schemaEncoding"]) == ("tf2_msgs/msg/TFMessage", "ros2msg")
            subscribe(client, {1: tf_channel["id"], 2: state_channel["id"]})
            # /tf_static was published once, before the recorder and before this client existed
            latched = next_message_data(client, TIMEOUT_S)
            assert latched is not None and latched[0] == 1
            tf = deserialize_message(latched[2], TFMessage)
            assert [t.child_frame_id for t in tf.transforms] == ["left_sole_link"]
            assert tf.transforms[0].header.frame_id == "leg_left_6_link"
            assert tf.transforms[0].transform.translation.z == pytest.approx(-0.1)
            # a stream: publish until a message reaches the client (the subscription is asynchronous)
            published = 0
            received = None
            while received is None:
                assert time.monotonic() < deadline, "no /centroidal_reference message reached the client"
                reference.publish(centroidal_state(published))
                published += 1
                received = next_message_data(client, 0.2)
                assert received is None or received[0] == 2, "the latched /tf_static came twice"
            _, state_time, state_payload = received
            state = deserialize_message(state_payload, lpg_msgs.CentroidalState)
            k = state.plan_id - 1000
            assert 0 <= k < published and state == centroidal_state(k)
    finally:
        executor.shutdown()
        thread.join(timeout=5)
        recorder.destroy_node()
        source.destroy_node()
    assert_port_closes(port)  # closed with the recorder
    # the same bytes and the same receive time as in the bag; the same schema text
    with open(next(recorder.bag_path.glob("*.mcap")), "rb") as stream:
        bag = [(m.log_time, m.data) for _, c, m in make_reader(stream).iter_messages(topics=["/centroidal_reference"])]
    assert (state_time, state_payload) in bag
    schema, channel = mcap_schema(recorder.bag_path, "/centroidal_reference")
    assert schema.data.decode() == state_channel["schema"] and channel.message_encoding == "cdr"
