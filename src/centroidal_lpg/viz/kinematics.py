"""Per-link transforms of a configuration (the content of /tf and /tf_static).

The URDF's links are Pinocchio's BODY frames. Each link gets one TF edge
from its parent link (the first BODY frame up the frame tree; the world for
the root link, whose placement is the floating base). An edge that crosses
no moving joint is constant and goes to /tf_static.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..contacts import quaternion_from_rotation, rotation_from_quaternion


@dataclass(frozen=True)
class TfEdge:
    """One transform of the TF tree.

    Attributes:
        parent: Parent frame name.
        child: Child frame name.
        transform_child_to_parent: Homogeneous transform, shape (4, 4).
        static: True when the transform does not depend on q.
    """

    parent: str
    child: str
    transform_child_to_parent: np.ndarray
    static: bool

    @property
    def translation(self) -> np.ndarray:
        """Child origin in the parent frame [m], shape (3,)."""
        return self.transform_child_to_parent[:3, 3]

    @property
    def quaternion_xyzw(self) -> np.ndarray:
        """Child orientation in the parent frame, unit quaternion (x, y, z, w)."""
        return quaternion_from_rotation(self.transform_child_to_parent[:3, :3])


def transform_from_pose(position: np.ndarray, quaternion_xyzw: np.ndarray) -> np.ndarray:
    """Homogeneous transform of a pose (position [m], quaternion x, y, z, w)."""
    quaternion = np.asarray(quaternion_xyzw, dtype=float)
    transform = np.eye(4)
    transform[:3, :3] = rotation_from_quaternion(*(quaternion / np.linalg.norm(quaternion)))
    transform[:3, 3] = position
    return transform


class LinkKinematics:
    """Forward kinematics of every URDF link of a free-flyer Pinocchio model.

    Args:
        model: ``pinocchio.Model`` built from a URDF with a free-flyer root.
        world_frame: Name of the fixed frame the floating base lives in.
    """

    def __init__(self, model, world_frame: str = "world") -> None:
        import pinocchio as pin

        self.model = model
        self.data = model.createData()
        self.world_frame = world_frame
        body = pin.FrameType.BODY
        self.link_frame_ids: dict[str, int] = {f.name: i for i, f in enumerate(model.frames) if f.type == body}
        self.parent_link: dict[str, str] = {}
        self.static: dict[str, bool] = {}
        for name, frame_id in self.link_frame_ids.items():
            ancestor = model.frames[frame_id].parentFrame
            while ancestor != 0 and model.frames[ancestor].type != body:
                ancestor = model.frames[ancestor].parentFrame
            if ancestor == 0:
                self.parent_link[name] = world_frame
                self.static[name] = False
            else:
                self.parent_link[name] = model.frames[ancestor].name
                # Same supporting joint: only fixed joints in between.
                self.static[name] = model.frames[ancestor].parentJoint == model.frames[frame_id].parentJoint
        self.root_links = tuple(n for n, p in self.parent_link.items() if p == world_frame)

    @property
    def links(self) -> tuple[str, ...]:
        """Link names in Pinocchio's frame order (parents before children)."""
        return tuple(self.link_frame_ids)

    def transforms_link_to_world(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """World placement of every link for configuration ``q``, shapes (4, 4)."""
        import pinocchio as pin

        pin.framesForwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        return {name: self.data.oMf[i].homogeneous.copy() for name, i in self.link_frame_ids.items()}

    def edges(self, q: np.ndarray) -> list[TfEdge]:
        """The TF tree of configuration ``q``: one edge per link."""
        import pinocchio as pin

        pin.framesForwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        edges = []
        for name, frame_id in self.link_frame_ids.items():
            parent = self.parent_link[name]
            placement_link_to_world = self.data.oMf[frame_id]
            if parent == self.world_frame:
                relative = placement_link_to_world.homogeneous.copy()
            else:
                parent_id = self.link_frame_ids[parent]
                relative = self.data.oMf[parent_id].actInv(placement_link_to_world).homogeneous.copy()
            edges.append(TfEdge(parent, name, relative, self.static[name]))
        return edges


def actuated_joint_names(model) -> tuple[str, ...]:
    """Names of the joints after the free flyer, in Pinocchio order."""
    return tuple(model.names[i] for i in range(2, model.njoints))


def joint_positions_from_q(model, q: np.ndarray) -> np.ndarray:
    """Joint angles of the actuated joints (one per joint), shape (njoints - 2,).

    Continuous joints (nq = 2: cos, sin) become an angle [rad].
    """
    positions = []
    for i in range(2, model.njoints):
        joint = model.joints[i]
        block = np.asarray(q[joint.idx_q:joint.idx_q + joint.nq])
        positions.append(float(block[0]) if joint.nq == 1 else float(np.arctan2(block[1], block[0])))
    return np.array(positions)


def q_from_joint_state(model, names: list[str] | tuple[str, ...], positions: np.ndarray,
                       base_position: np.ndarray, base_quaternion_xyzw: np.ndarray,
                       q_default: np.ndarray) -> np.ndarray:
    """Pinocchio configuration from a JointState and the floating-base pose.

    Args:
        model: Free-flyer Pinocchio model.
        names: Joint names of the JointState.
        positions: Their positions [rad or m], same length.
        base_position: Base origin in the world [m], shape (3,).
        base_quaternion_xyzw: Base orientation (x, y, z, w).
        q_default: Configuration used for joints the message does not name.

    Returns:
        q = [base xyz, base quaternion xyzw, joints], shape (nq,).
    """
    q = np.array(q_default, dtype=float)
    q[:3] = base_position
    quaternion = np.asarray(base_quaternion_xyzw, dtype=float)
    q[3:7] = quaternion / np.linalg.norm(quaternion)
    for name, value in zip(names, positions):
        if not model.existJointName(name):
            continue
        joint = model.joints[model.getJointId(name)]
        if joint.nq == 1:
            q[joint.idx_q] = value
        elif joint.nq == 2:
            q[joint.idx_q:joint.idx_q + 2] = (np.cos(value), np.sin(value))
    return q
