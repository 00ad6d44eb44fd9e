"""viz node: what Foxglove's 3D panel (and the recorder's bag) needs to show
the robot moving.

Subscribes:

* ``joint_states`` (sensor_msgs/JointState): actuated joints, from the ik node;
* ``ik/base_pose`` (geometry_msgs/PoseStamped): the floating base, same stamps;
* ``contact_sequence`` (lpg_msgs/ContactSequence, transient_local);
* ``centroidal_reference`` (lpg_msgs/CentroidalState): CoM reference and forces.

Publishes (scene content from :mod:`centroidal_lpg.viz`):

* ``/robot_description`` (std_msgs/String, transient_local): the URDF, mesh
  URIs rewritten to ``file://``;
* ``/tf_static`` (transient_local) and ``/tf`` (tf2_msgs/TFMessage): every
  link, from Pinocchio's forward kinematics of joint states + base pose;
* ``markers/robot`` and ``markers/terrain`` (transient_local) and, every
  ``marker_period`` seconds of message time, ``markers/contacts``,
  ``markers/com``, ``markers/forces`` (visualization_msgs/MarkerArray).

Run alone: ``python -m centroidal_lpg.nodes.viz_node --robot talos --scenario flat_walk``.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
from geometry_msgs.msg import Point, PoseStamped, TransformStamped
from lpg_msgs.msg import CentroidalState as CentroidalStateMsg
from lpg_msgs.msg import ContactSequence as ContactSequenceMsg
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import Marker as MarkerMsg
from visualization_msgs.msg import MarkerArray

from ..robot import load_robot
from ..scenario import load_scenario
from ..viz.kinematics import TfEdge, q_from_joint_state
from ..viz.markers import Marker
from ..viz.scene import DYNAMIC_MARKER_TOPICS, SceneBuilder
from .common import QOS_LATCHED, QOS_STREAM, TOPIC_BASE_POSE, TOPIC_JOINT_STATES, TOPIC_REFERENCE, \
    TOPIC_SEQUENCE, CountingNode
from .conversions import sequence_from_msg, stamp_ns, time_to_msg, xyz_of

QOS_TF = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.VOLATILE)
"""/tf: tf2's own default profile."""

PAIRING_DEPTH = 200
"""Stamps kept while a joint state waits for its base pose (and back)."""


def tf_message(edges: list[TfEdge], time_s: float) -> TFMessage:
    """TFMessage of TF edges stamped ``time_s`` [s]."""
    stamp = time_to_msg(time_s)
    transforms = []
    for edge in edges:
        transform = TransformStamped()
        transform.header.stamp = stamp
        transform.header.frame_id = edge.parent
        transform.child_frame_id = edge.child
        t = transform.transform.translation
        t.x, t.y, t.z = (float(v) for v in edge.translation)
        r = transform.transform.rotation
        r.x, r.y, r.z, r.w = (float(v) for v in edge.quaternion_xyzw)
        transforms.append(transform)
    return TFMessage(transforms=transforms)


def marker_array_msg(markers: list[Marker], time_s: float) -> MarkerArray:
    """MarkerArray of scene markers stamped ``time_s`` [s]."""
    stamp = time_to_msg(time_s)
    out = []
    for m in markers:
        msg = MarkerMsg(ns=m.ns, id=int(m.id), type=int(m.type), action=int(m.action),
                        frame_locked=bool(m.frame_locked))
        msg.header.stamp = stamp
        msg.header.frame_id = m.frame_id
        msg.pose.position = Point(x=float(m.position[0]), y=float(m.position[1]), z=float(m.position[2]))
        o = msg.pose.orientation
        o.x, o.y, o.z, o.w = (float(v) for v in m.quaternion_xyzw)
        msg.scale.x, msg.scale.y, msg.scale.z = (float(v) for v in m.scale)
        msg.color.r, msg.color.g, msg.color.b, msg.color.a = (float(v) for v in m.color)
        msg.points = [Point(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in m.points]
        out.append(msg)
    return MarkerArray(markers=out)


class VizNode(CountingNode):
    """Scene publisher (see the module docstring).

    Parameters: ``robot``, ``scenario`` (terrain boxes; '' for none),
    ``world_frame``, ``newtons_per_metre`` [N/m], ``marker_period`` [s],
    ``mesh_faces`` (triangles per link in ``markers/robot``),
    ``package_uris`` (keep the URDF's ``package://`` mesh URIs instead of
    this machine's ``file://`` paths).
    """

    def __init__(self, **node_options) -> None:
        super().__init__("viz", **node_options)
        robot_name = self.declare_parameter("robot", "talos").value
        scenario = self.declare_parameter("scenario", "").value
        self.world_frame = self.declare_parameter("world_frame", "world").value
        newtons_per_metre = float(self.declare_parameter("newtons_per_metre", 1000.0).value)
        self.marker_period = float(self.declare_parameter("marker_period", 0.05).value)
        mesh_faces = int(self.declare_parameter("mesh_faces", 600).value)
        package_uris = bool(self.declare_parameter("package_uris", False).value)
        self.robot = load_robot(robot_name)
        self.scene = SceneBuilder(self.robot, self.world_frame, newtons_per_metre)
        terrain = load_scenario(scenario).terrain if scenario else ()

        self.tf_publisher = self.create_publisher(TFMessage, "/tf", QOS_TF)
        self.tf_static_publisher = self.create_publisher(TFMessage, "/tf_static", QOS_LATCHED)
        self.description_publisher = self.create_publisher(String, "/robot_description", QOS_LATCHED)
        self.marker_publishers = {topic: self.create_publisher(MarkerArray, topic, QOS_STREAM)
                                  for topic in DYNAMIC_MARKER_TOPICS}
        static_markers = self.scene.static_markers(terrain, mesh_faces)
        self.static_marker_publishers = {topic: self.create_publisher(MarkerArray, topic, QOS_LATCHED)
                                         for topic in static_markers}

        # Latched content goes out once, now; late joiners (Foxglove, the recorder) still get it.
        start = self.get_clock().now().nanoseconds * 1e-9
        self.description_publisher.publish(String(data=self.scene.robot_description(package_uris)))
        self.tf_static_publisher.publish(tf_message(self.scene.static_tf(), start))
        for topic, markers in static_markers.items():
            self.static_marker_publishers[topic].publish(marker_array_msg(markers, start))

        self._joint_states: dict[int, JointState] = {}
        self._base_poses: dict[int, PoseStamped] = {}
        self._references: dict[int, CentroidalStateMsg] = {}
        self._next_markers_s = -np.inf
        self.frames = 0
        self.references = 0
        self.create_subscription(JointState, TOPIC_JOINT_STATES, self._on_joint_state, QOS_STREAM)
        self.create_subscription(PoseStamped, TOPIC_BASE_POSE, self._on_base_pose, QOS_STREAM)
        self.create_subscription(ContactSequenceMsg, TOPIC_SEQUENCE, self._on_sequence, QOS_LATCHED)
        self.create_subscription(CentroidalStateMsg, TOPIC_REFERENCE, self._on_reference, QOS_STREAM)

    def _on_sequence(self, msg: ContactSequenceMsg) -> None:
        sequence, start_s = sequence_from_msg(msg)
        self.scene.set_sequence(sequence, start_s)
        self._next_markers_s = -np.inf

    def _on_reference(self, msg: CentroidalStateMsg) -> None:
        self._references[stamp_ns(msg.header.stamp)] = msg
        _trim(self._references)
        self.references += 1

    def _on_joint_state(self, msg: JointState) -> None:
        key = stamp_ns(msg.header.stamp)
        self._joint_states[key] = msg
        _trim(self._joint_states)
        self._try_publish(key)

    def _on_base_pose(self, msg: PoseStamped) -> None:
        key = stamp_ns(msg.header.stamp)
        self._base_poses[key] = msg
        _trim(self._base_poses)
        self._try_publish(key)

    def _reference_at(self, key: int) -> CentroidalStateMsg | None:
        if key in self._references:
            return self._references[key]
        earlier = [k for k in self._references if k <= key]
        return self._references[max(earlier)] if earlier else None

    def _try_publish(self, key: int) -> None:
        """Publish the frame of stamp ``key`` once its joint state and base pose are both in."""
        if key not in self._joint_states or key not in self._base_poses:
            return
        joints, base = self._joint_states.pop(key), self._base_poses.pop(key)
        p, o = base.pose.position, base.pose.orientation
        q = q_from_joint_state(self.robot.model, list(joints.name), np.asarray(joints.position),
                               np.array([p.x, p.y, p.z]), np.array([o.x, o.y, o.z, o.w]), self.robot.q_reference)
        time_s = key * 1e-9
        # The reference of this stamp, or the latest before it when it has not arrived yet.
        reference = self._reference_at(key)
        reference_com, forces = None, None
        if reference is not None:
            reference_com = xyz_of(reference.com)
            forces = {c.effector: (np.array([xyz_of(pt.position) for pt in c.points]).reshape(-1, 3),
                                   np.array([xyz_of(pt.force) for pt in c.points]).reshape(-1, 3))
                      for c in reference.contacts}
        with_markers = time_s >= self._next_markers_s - 1e-6
        frame = self.scene.frame(time_s, q, reference_com, forces, with_markers)
        self.tf_publisher.publish(tf_message(frame.tf, time_s))
        self.frames += 1
        if with_markers:
            for topic, markers in frame.markers.items():
                self.marker_publishers[topic].publish(marker_array_msg(markers, time_s))
            self._next_markers_s = time_s + self.marker_period


def _trim(buffer: dict[int, object]) -> None:
    while len(buffer) > PAIRING_DEPTH:
        del buffer[min(buffer)]


def main(argv: list[str] | None = None) -> int:
    """Run the node alone: ``python -m centroidal_lpg.nodes.viz_node``."""
    from .process import spin_node

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="talos")
    parser.add_argument("--scenario", default="", help="scenario whose terrain boxes to draw")
    parser.add_argument("--package-uris", action="store_true",
                        help="keep package:// mesh URIs in /robot_description (see docs/visualization.md)")
    args, ros_args = parser.parse_known_args(argv)
    return spin_node(VizNode, ros_args, {"robot": args.robot, "scenario": args.scenario,
                                         "package_uris": args.package_uris})


if __name__ == "__main__":
    sys.exit(main())
