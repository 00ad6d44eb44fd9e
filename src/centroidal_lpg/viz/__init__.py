"""ROS-free scene building for display: per-link TF from Pinocchio forward
kinematics, marker content (contacts, friction cones, forces, CoM, terrain,
robot meshes), scene bags written and read with rosbags."""

from .bag import RecordedScene, SceneBagWriter, compose_tf, read_scene_bag, write_motion_bag
from .kinematics import LinkKinematics, TfEdge, q_from_joint_state
from .markers import Marker, MarkerAction, MarkerType
from .scene import DYNAMIC_MARKER_TOPICS, STATIC_MARKER_TOPICS, SceneBuilder, SceneFrame, forces_from_state

__all__ = ["RecordedScene", "SceneBagWriter", "compose_tf", "read_scene_bag", "write_motion_bag",
           "LinkKinematics", "TfEdge", "q_from_joint_state", "Marker", "MarkerAction", "MarkerType",
           "DYNAMIC_MARKER_TOPICS", "STATIC_MARKER_TOPICS", "SceneBuilder", "SceneFrame", "forces_from_state"]
