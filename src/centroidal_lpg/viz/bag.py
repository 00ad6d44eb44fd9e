"""Scene topics in rosbag2 MCAP bags, with rosbags only (no rclpy).

:class:`SceneBagWriter` writes what Foxglove's 3D panel needs
(``/robot_description``, ``/tf``, ``/tf_static``, marker arrays) plus the
joint states and base pose they come from; :func:`write_motion_bag` turns an
IK motion into such a bag. :func:`read_scene_bag` reads any bag that holds
these topics (one written here or by the pipeline's recorder) for the
browser viewer, the PNG renderer and the tests.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..contacts import ContactSequence
from ..robot import RobotModel
from ..scenario import Box
from ..trajectory import CentroidalTrajectory
from .kinematics import TfEdge, actuated_joint_names, joint_positions_from_q, transform_from_pose
from .markers import Marker, MarkerAction, MarkerType
from .scene import DYNAMIC_MARKER_TOPICS, STATIC_MARKER_TOPICS, SceneBuilder, forces_from_state

TF_TYPE = "tf2_msgs/msg/TFMessage"
BASE_POSE_TOPIC = "/ik/base_pose"
"""The floating base, published by the ik node next to /joint_states."""
MARKER_ARRAY_TYPE = "visualization_msgs/msg/MarkerArray"


def _latched_qos():
    from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                    QosTime)

    never = QosTime(0, 0)
    return Qos(QosHistory.KEEP_LAST, 1, QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL,
               never, never, QosLiveliness.AUTOMATIC, never, False)


def _stamp(ts, time: float):
    nanoseconds = int(round(time * 1e9))
    return ts.types["builtin_interfaces/msg/Time"](sec=nanoseconds // 1_000_000_000,
                                                   nanosec=nanoseconds % 1_000_000_000)


class SceneBagWriter:
    """Writes scene topics into a new rosbag2 (version 9) MCAP bag.

    Args:
        path: Bag folder to create (must not exist).

    Use as a context manager; the bag is complete (summary, metadata.yaml)
    when it closes.
    """

    def __init__(self, path: Path | str) -> None:
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore

        self.typestore = get_typestore(Stores.ROS2_JAZZY)
        self._writer = Writer(Path(path), version=9, storage_plugin=StoragePlugin.MCAP)
        self._connections: dict[str, object] = {}

    def __enter__(self) -> "SceneBagWriter":
        self._writer.open()
        return self

    def __exit__(self, *exc) -> None:
        self._writer.close()

    def _write(self, topic: str, msgtype: str, message, time: float, latched: bool = False) -> None:
        if topic not in self._connections:
            qos = [_latched_qos()] if latched else []
            self._connections[topic] = self._writer.add_connection(topic, msgtype, typestore=self.typestore,
                                                                   offered_qos_profiles=qos)
        data = self.typestore.serialize_cdr(message, msgtype)
        self._writer.write(self._connections[topic], int(round(time * 1e9)), data)

    def _header(self, time: float, frame_id: str):
        return self.typestore.types["std_msgs/msg/Header"](stamp=_stamp(self.typestore, time), frame_id=frame_id)

    def write_robot_description(self, urdf: str, time: float) -> None:
        """``/robot_description`` (std_msgs/String, latched)."""
        self._write("/robot_description", "std_msgs/msg/String",
                    self.typestore.types["std_msgs/msg/String"](data=urdf), time, latched=True)

    def tf_message(self, edges: list[TfEdge], time: float):
        """tf2_msgs/TFMessage of TF edges stamped ``time`` [s]."""
        types = self.typestore.types
        transforms = []
        for edge in edges:
            x, y, z = edge.translation
            qx, qy, qz, qw = edge.quaternion_xyzw
            transforms.append(types["geometry_msgs/msg/TransformStamped"](
                header=self._header(time, edge.parent), child_frame_id=edge.child,
                transform=types["geometry_msgs/msg/Transform"](
                    translation=types["geometry_msgs/msg/Vector3"](x=float(x), y=float(y), z=float(z)),
                    rotation=types["geometry_msgs/msg/Quaternion"](x=float(qx), y=float(qy), z=float(qz),
                                                                   w=float(qw)))))
        return types[TF_TYPE](transforms=transforms)

    def write_tf(self, edges: list[TfEdge], time: float, static: bool = False) -> None:
        """``/tf`` or ``/tf_static`` (latched) with these edges."""
        self._write("/tf_static" if static else "/tf", TF_TYPE, self.tf_message(edges, time), time, latched=static)

    def marker_array(self, markers: list[Marker], time: float):
        """visualization_msgs/MarkerArray of markers stamped ``time`` [s]."""
        types = self.typestore.types
        point = types["geometry_msgs/msg/Point"]
        empty_image = types["sensor_msgs/msg/CompressedImage"](header=self._header(0.0, ""), format="",
                                                               data=np.zeros(0, dtype=np.uint8))
        result = []
        for m in markers:
            result.append(types["visualization_msgs/msg/Marker"](
                header=self._header(time, m.frame_id), ns=m.ns, id=int(m.id), type=int(m.type),
                action=int(m.action),
                pose=types["geometry_msgs/msg/Pose"](
                    position=point(x=float(m.position[0]), y=float(m.position[1]), z=float(m.position[2])),
                    orientation=types["geometry_msgs/msg/Quaternion"](*map(float, m.quaternion_xyzw))),
                scale=types["geometry_msgs/msg/Vector3"](*map(float, m.scale)),
                color=types["std_msgs/msg/ColorRGBA"](*map(float, m.color)),
                lifetime=types["builtin_interfaces/msg/Duration"](sec=0, nanosec=0),
                frame_locked=bool(m.frame_locked),
                points=[point(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in m.points],
                colors=[], texture_resource="", texture=empty_image, uv_coordinates=[], text="",
                mesh_resource="",
                mesh_file=types["visualization_msgs/msg/MeshFile"](filename="", data=np.zeros(0, dtype=np.uint8)),
                mesh_use_embedded_materials=False))
        return types[MARKER_ARRAY_TYPE](markers=result)

    def write_markers(self, topic: str, markers: list[Marker], time: float, latched: bool = False) -> None:
        """A MarkerArray on ``topic`` (written as ``/<topic>``)."""
        self._write("/" + topic.lstrip("/"), MARKER_ARRAY_TYPE, self.marker_array(markers, time), time, latched)

    def write_joint_state(self, names: tuple[str, ...], positions: np.ndarray, time: float) -> None:
        """``/joint_states`` (sensor_msgs/JointState of the actuated joints)."""
        self._write("/joint_states", "sensor_msgs/msg/JointState",
                    self.typestore.types["sensor_msgs/msg/JointState"](
                        header=self._header(time, ""), name=list(names),
                        position=np.asarray(positions, dtype=float), velocity=np.zeros(0),
                        effort=np.zeros(0)), time)

    def write_base_pose(self, position: np.ndarray, quaternion_xyzw: np.ndarray, time: float,
                        frame_id: str = "world") -> None:
        """``/ik/base_pose`` (geometry_msgs/PoseStamped of the floating base), as the ik node publishes it."""
        types = self.typestore.types
        pose = types["geometry_msgs/msg/Pose"](
            position=types["geometry_msgs/msg/Point"](*map(float, position)),
            orientation=types["geometry_msgs/msg/Quaternion"](*map(float, quaternion_xyzw)))
        self._write(BASE_POSE_TOPIC, "geometry_msgs/msg/PoseStamped",
                    types["geometry_msgs/msg/PoseStamped"](header=self._header(time, frame_id), pose=pose), time)


def write_motion_bag(path: Path | str, robot: RobotModel, sequence: ContactSequence, times: np.ndarray,
                     q: np.ndarray, reference: CentroidalTrajectory | None = None,
                     terrain: tuple[Box, ...] = (), marker_period: float = 0.05, start_time: float = 0.0,
                     max_faces: int = 600) -> Path:
    """Write a whole-body motion as a scene bag.

    Args:
        path: Bag folder to create.
        robot: The robot.
        sequence: Its contact sequence (first phase at ``start_time``).
        times: Sample times from the sequence start [s], shape (N,).
        q: Configurations [base xyz, quaternion xyzw, joints], shape (N, nq).
        reference: Centroidal reference (CoM, forces) drawn next to the
            realised CoM, or None.
        terrain: Boxes to draw.
        marker_period: Time between two marker arrays [s] (TF goes out at
            every sample).
        start_time: Stamp of the sequence start [s].
        max_faces: Triangles per link mesh in ``markers/robot``.

    Returns:
        The bag folder.
    """
    builder = SceneBuilder(robot)
    builder.set_sequence(sequence, start_time)
    names = actuated_joint_names(robot.model)
    with SceneBagWriter(path) as writer:
        writer.write_robot_description(builder.robot_description(), start_time)
        writer.write_tf(builder.static_tf(), start_time, static=True)
        for topic, markers in builder.static_markers(terrain, max_faces).items():
            writer.write_markers(topic, markers, start_time, latched=True)
        next_markers = float(times[0])
        for t, q_t in zip(np.asarray(times, dtype=float), np.asarray(q, dtype=float)):
            stamp = start_time + t
            state = reference.state_at(t) if reference is not None else None
            forces = forces_from_state(state, sequence, robot) if state is not None else None
            with_markers = t >= next_markers - 1e-9
            frame = builder.frame(stamp, q_t, None if state is None else state.com, forces, with_markers)
            writer.write_joint_state(names, joint_positions_from_q(robot.model, q_t), stamp)
            writer.write_base_pose(q_t[:3], q_t[3:7], stamp)
            writer.write_tf(frame.tf, stamp)
            if with_markers:
                for topic, markers in frame.markers.items():
                    writer.write_markers(topic, markers, stamp)
                next_markers += marker_period
    return Path(path)


# ---------------------------------------------------------------- reading

def marker_from_message(message) -> Marker:
    """Marker dataclass of a decoded visualization_msgs/Marker."""
    pose = message.pose
    points = np.array([[p.x, p.y, p.z] for p in message.points]).reshape(-1, 3)
    action = MarkerAction(message.action) if message.action in (0, 2, 3) else MarkerAction.ADD
    try:
        kind = MarkerType(message.type)
    except ValueError:  # a type we do not draw (text, mesh resource, ...)
        kind = None
    return Marker(message.ns, int(message.id), kind, message.header.frame_id,
                  np.array([pose.position.x, pose.position.y, pose.position.z]),
                  np.array([pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w]),
                  np.array([message.scale.x, message.scale.y, message.scale.z]),
                  np.array([message.color.r, message.color.g, message.color.b, message.color.a]),
                  points, action, bool(message.frame_locked))


def _seconds(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


@dataclass
class RecordedScene:
    """Scene topics of a bag, in time order (times = bag receive times [s]).

    Attributes:
        robot_description: URDF text of ``/robot_description`` ('' if none).
        static_edges: ``/tf_static`` edges, child -> (parent, transform (4, 4)).
        tf: ``/tf`` messages: (time, {child: (parent, transform)}).
        markers: Per marker topic (without the leading ``/``): (time, markers).
        joint_states: (stamp, names, positions) of ``/joint_states``.
        base_poses: (stamp, position (3,), quaternion xyzw (4,)) of ``/ik/base_pose``.
        tf_stamps: Header stamp of each ``/tf`` message [s] (its first transform's).
        topics: Every topic of the bag with its message type.
    """

    robot_description: str = ""
    static_edges: dict[str, tuple[str, np.ndarray]] = field(default_factory=dict)
    tf: list[tuple[float, dict[str, tuple[str, np.ndarray]]]] = field(default_factory=list)
    markers: dict[str, list[tuple[float, list[Marker]]]] = field(default_factory=lambda: defaultdict(list))
    joint_states: list[tuple[float, list[str], np.ndarray]] = field(default_factory=list)
    base_poses: list[tuple[float, np.ndarray, np.ndarray]] = field(default_factory=list)
    tf_stamps: list[float] = field(default_factory=list)
    topics: dict[str, str] = field(default_factory=dict)

    @property
    def times(self) -> np.ndarray:
        """Times of the ``/tf`` messages [s]: the replay timeline."""
        return np.array([t for t, _ in self.tf])

    def markers_at(self, topic: str, time: float) -> list[Marker]:
        """Latest marker array of ``topic`` at or before ``time`` (the first
        one before it starts)."""
        series = self.markers.get(topic, [])
        if not series:
            return []
        stamps = [t for t, _ in series]
        index = max(int(np.searchsorted(stamps, time + 1e-9, side="right")) - 1, 0)
        return series[index][1]

    def world_poses(self, world_frame: str = "world") -> list[dict[str, np.ndarray]]:
        """World placement of every TF frame at each ``/tf`` message: the
        static edges plus the latest dynamic edge of each child, shapes (4, 4)."""
        edges = dict(self.static_edges)
        series = []
        for _, dynamic in self.tf:
            edges.update(dynamic)
            series.append(compose_tf(edges, world_frame))
        return series


def compose_tf(edges: dict[str, tuple[str, np.ndarray]], world_frame: str = "world") -> dict[str, np.ndarray]:
    """World placement of every frame reachable from ``world_frame`` through
    ``edges`` (child -> (parent, transform child to parent))."""
    world: dict[str, np.ndarray] = {world_frame: np.eye(4)}

    def resolve(child: str, depth: int) -> np.ndarray | None:
        if child in world:
            return world[child]
        if child not in edges or depth > len(edges):
            return None
        parent, transform = edges[child]
        parent_world = resolve(parent, depth + 1)
        if parent_world is None:
            return None
        world[child] = parent_world @ transform
        return world[child]

    for child in edges:
        resolve(child, 0)
    return world


def _edges_from_tf(message) -> dict[str, tuple[str, np.ndarray]]:
    edges = {}
    for transform in message.transforms:
        t, r = transform.transform.translation, transform.transform.rotation
        edges[transform.child_frame_id] = (transform.header.frame_id,
                                           transform_from_pose(np.array([t.x, t.y, t.z]),
                                                               np.array([r.x, r.y, r.z, r.w])))
    return edges


def read_scene_bag(path: Path | str) -> RecordedScene:
    """Read the scene topics of a bag folder (or its ``.mcap`` file).

    Raises:
        FileNotFoundError: No bag there.
    """
    from rosbags.highlevel import AnyReader

    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no bag at {path}")
    scene = RecordedScene()
    with AnyReader([path]) as reader:
        scene.topics = {c.topic: c.msgtype for c in reader.connections}
        wanted = [c for c in reader.connections
                  if c.topic in ("/robot_description", "/tf", "/tf_static", "/joint_states", BASE_POSE_TOPIC)
                  or c.msgtype == MARKER_ARRAY_TYPE]
        for connection, timestamp, data in reader.messages(connections=wanted):
            message = reader.deserialize(data, connection.msgtype)
            time = timestamp * 1e-9
            topic = connection.topic
            if topic == "/robot_description":
                scene.robot_description = message.data
            elif topic == "/tf_static":
                scene.static_edges.update(_edges_from_tf(message))
            elif topic == "/tf":
                scene.tf.append((time, _edges_from_tf(message)))
                scene.tf_stamps.append(_seconds(message.transforms[0].header.stamp) if message.transforms else time)
            elif topic == "/joint_states":
                scene.joint_states.append((_seconds(message.header.stamp), list(message.name),
                                           np.asarray(message.position, dtype=float)))
            elif topic == BASE_POSE_TOPIC:
                p, o = message.pose.position, message.pose.orientation
                scene.base_poses.append((_seconds(message.header.stamp), np.array([p.x, p.y, p.z]),
                                         np.array([o.x, o.y, o.z, o.w])))
            else:
                markers = [marker_from_message(m) for m in message.markers]
                scene.markers[topic.lstrip("/")].append((time, [m for m in markers if m.type is not None]))
    return scene


__all__ = ["SceneBagWriter", "write_motion_bag", "read_scene_bag", "RecordedScene", "marker_from_message",
           "DYNAMIC_MARKER_TOPICS", "STATIC_MARKER_TOPICS"]
