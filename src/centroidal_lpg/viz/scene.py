"""One scene, built the same way for the viz node, the bag writer, the
browser viewer and the PNG renderer: TF edges from a configuration and the
marker arrays of the topics ``markers/contacts``, ``markers/com``,
``markers/forces`` (per instant) and ``markers/terrain``, ``markers/robot``
(once, latched)."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ..contacts import ContactSequence
from ..robot import RobotModel
from ..scenario import Box
from ..trajectory import CentroidalState
from .kinematics import LinkKinematics, TfEdge
from .markers import (Marker, active_contact_markers, com_markers, contact_points_world, delete_all,
                      force_markers, friction_cone_markers, planned_contact_markers, terrain_markers)
from .meshes import robot_description, robot_mesh_markers

DYNAMIC_MARKER_TOPICS = ("markers/contacts", "markers/com", "markers/forces")
STATIC_MARKER_TOPICS = ("markers/terrain", "markers/robot")


@dataclass(frozen=True)
class SceneFrame:
    """What changes at one instant.

    Attributes:
        time: Stamp [s].
        tf: Moving TF edges (the floating base and every non-fixed joint).
        markers: Marker arrays by topic (``DYNAMIC_MARKER_TOPICS``), each
            starting with a DELETEALL.
        realised_com: CoM of the configuration [m], shape (3,).
    """

    time: float
    tf: list[TfEdge]
    markers: dict[str, list[Marker]]
    realised_com: np.ndarray


ContactForces = dict[str, tuple[np.ndarray, np.ndarray]]
"""Per effector: contact points in the world [m] (P, 3) and forces [N] (P, 3)."""


def forces_from_state(state: CentroidalState, sequence: ContactSequence, robot: RobotModel) -> ContactForces:
    """Contact points and forces of a centroidal state, the points taken from
    the sequence's contacts active at ``state.time``."""
    phase = sequence.phase_at(state.time)
    result: ContactForces = {}
    for name, forces in state.contact_forces.items():
        patch = phase.contact(name)
        if patch is None:
            continue
        points = contact_points_world(patch, robot.config.effectors[name])
        result[name] = (points, np.asarray(forces, dtype=float).reshape(len(points), 3))
    return result


@dataclass
class _Trail:
    spacing: float
    points: list[np.ndarray] = field(default_factory=list)

    def add(self, point: np.ndarray | None) -> np.ndarray:
        if point is not None and (not self.points or np.linalg.norm(point - self.points[-1]) >= self.spacing):
            self.points.append(np.array(point, dtype=float))
        return np.array(self.points).reshape(-1, 3)


class SceneBuilder:
    """Builds TF and markers for one robot.

    Args:
        robot: The robot.
        world_frame: Fixed frame name.
        newtons_per_metre: Force arrow scale [N/m].
        cone_height: Friction cone length [m].
        trail_spacing: Distance between stored CoM path points [m].
    """

    def __init__(self, robot: RobotModel, world_frame: str = "world", newtons_per_metre: float = 1000.0,
                 cone_height: float = 0.08, trail_spacing: float = 0.01) -> None:
        self.robot = robot
        self.world_frame = world_frame
        self.kinematics = LinkKinematics(robot.model, world_frame)
        self.newtons_per_metre = newtons_per_metre
        self.cone_height = cone_height
        self.trail_spacing = trail_spacing
        self.sequence: ContactSequence | None = None
        self.sequence_start = 0.0
        self._planned: list[Marker] = []
        self._reference_trail = _Trail(trail_spacing)
        self._realised_trail = _Trail(trail_spacing)

    def set_sequence(self, sequence: ContactSequence, start_time: float = 0.0) -> None:
        """Use a new contact sequence, its first phase starting at ``start_time`` [s]."""
        self.sequence = sequence
        self.sequence_start = start_time
        self._planned = planned_contact_markers(sequence, self.robot.config, self.world_frame)
        self._reference_trail = _Trail(self.trail_spacing)
        self._realised_trail = _Trail(self.trail_spacing)

    def robot_description(self, package_uris: bool = False) -> str:
        """URDF for ``/robot_description``: mesh URIs as absolute ``file://``
        paths of this machine, or as the URDF's own ``package://`` URIs."""
        if package_uris:
            return self.robot.config.urdf_path.read_text()
        return robot_description(self.robot.config.urdf_path)

    def static_tf(self) -> list[TfEdge]:
        """The constant TF edges (fixed joints), for ``/tf_static``."""
        return [edge for edge in self.kinematics.edges(self.robot.q_reference) if edge.static]

    def static_markers(self, terrain: tuple[Box, ...] | list[Box] = (), max_faces: int = 600
                       ) -> dict[str, list[Marker]]:
        """Latched marker arrays: terrain boxes and the robot's meshes."""
        return {"markers/terrain": [delete_all(self.world_frame)] + terrain_markers(terrain, self.world_frame),
                "markers/robot": robot_mesh_markers(self.robot.config.urdf_path.read_text(), max_faces)}

    def frame(self, time: float, q: np.ndarray, reference_com: np.ndarray | None = None,
              forces: ContactForces | None = None, with_markers: bool = True) -> SceneFrame:
        """TF and markers at ``time`` [s] for configuration ``q``.

        Args:
            time: Stamp [s] (same clock as ``set_sequence``'s start time).
            q: Pinocchio configuration [base xyz, quaternion xyzw, joints].
            reference_com: CoM reference [m], shape (3,), or None.
            forces: Contact points and forces to draw, or None.
            with_markers: False: TF and the CoM paths only (markers stay
                empty), for instants whose markers are not published.
        """
        import pinocchio as pin

        edges = [edge for edge in self.kinematics.edges(q) if not edge.static]
        realised_com = pin.centerOfMass(self.robot.model, self.kinematics.data, np.asarray(q, dtype=float)).copy()
        reference = None if reference_com is None else np.asarray(reference_com, dtype=float)
        reference_trail = self._reference_trail.add(reference)
        realised_trail = self._realised_trail.add(realised_com)
        if not with_markers:
            return SceneFrame(time, edges, {}, realised_com)
        frame_id = self.world_frame
        contacts, forces_array = [delete_all(frame_id)], [delete_all(frame_id)]
        if self.sequence is not None:
            time_in_sequence = time - self.sequence_start
            contacts += self._planned
            contacts += active_contact_markers(self.sequence, self.robot.config, time_in_sequence, frame_id)
            forces_array += friction_cone_markers(self.sequence, self.robot.config, time_in_sequence,
                                                  self.cone_height, frame_id)
        for points, values in (forces or {}).values():
            arrows = force_markers(points, values, self.newtons_per_metre, frame_id=frame_id)
            # Ids restart per effector; keep them unique within the namespace.
            forces_array += [replace(m, id=len(forces_array) + i) for i, m in enumerate(arrows)]
        com = [delete_all(frame_id)] + com_markers(reference, realised_com, reference_trail, realised_trail,
                                                   frame_id)
        return SceneFrame(time, edges, {"markers/contacts": contacts, "markers/com": com,
                                        "markers/forces": forces_array}, realised_com)
