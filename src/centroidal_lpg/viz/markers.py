"""ROS-free content of ``visualization_msgs/Marker``: contact patches, friction
cones, contact forces, CoM reference and realised CoM, terrain boxes.

Only the fields we use are kept; :mod:`centroidal_lpg.viz.bag` and the viz
node turn these into messages, the viewer and the PNG renderer draw them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np

from ..contacts import ContactPatch, ContactSequence, quaternion_from_rotation
from ..robot import EffectorConfig, RobotConfig
from ..scenario import Box


class MarkerType(IntEnum):
    """``visualization_msgs/Marker`` type constants."""

    ARROW = 0
    CUBE = 1
    SPHERE = 2
    CYLINDER = 3
    LINE_STRIP = 4
    LINE_LIST = 5
    TRIANGLE_LIST = 11


class MarkerAction(IntEnum):
    """``visualization_msgs/Marker`` action constants."""

    ADD = 0
    DELETE = 2
    DELETEALL = 3


@dataclass(frozen=True)
class Marker:
    """One marker (the subset of ``visualization_msgs/Marker`` we use).

    Attributes:
        ns: Namespace.
        id: Id, unique within the namespace.
        type: Geometry kind.
        frame_id: Frame the pose and points are expressed in.
        position: Pose origin [m], shape (3,).
        quaternion_xyzw: Pose orientation, shape (4,).
        scale: Marker scale [m] (for ARROW with points: shaft diameter, head
            diameter, head length), shape (3,).
        color: RGBA in [0, 1], shape (4,).
        points: Points in the pose frame [m], shape (N, 3).
        action: ADD or DELETEALL.
        frame_locked: Re-attach to ``frame_id`` as TF moves (robot links).
    """

    ns: str
    id: int
    type: MarkerType
    frame_id: str = "world"
    position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    quaternion_xyzw: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 0.0, 1.0]))
    scale: np.ndarray = field(default_factory=lambda: np.ones(3))
    color: np.ndarray = field(default_factory=lambda: np.array([1.0, 1.0, 1.0, 1.0]))
    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    action: MarkerAction = MarkerAction.ADD
    frame_locked: bool = False


def delete_all(frame_id: str = "world") -> Marker:
    """A DELETEALL marker: put first in an array so stale markers disappear."""
    return Marker("", 0, MarkerType.ARROW, frame_id, action=MarkerAction.DELETEALL)


EFFECTOR_COLORS = ((0.15, 0.55, 1.0), (1.0, 0.45, 0.15), (0.2, 0.75, 0.3), (0.65, 0.35, 0.9))
"""RGB per effector, in the robot config's effector order."""


def effector_color(config: RobotConfig, effector: str, alpha: float = 1.0) -> np.ndarray:
    """RGBA of an effector (stable across runs: config order)."""
    index = list(config.effectors).index(effector) if effector in config.effectors else 0
    return np.array([*EFFECTOR_COLORS[index % len(EFFECTOR_COLORS)], alpha])


def contact_points_world(patch: ContactPatch, effector: EffectorConfig) -> np.ndarray:
    """Contact points of a patch in the world [m], shape (P, 3)."""
    points_in_contact = effector.points_in_contact_frame
    return points_in_contact @ np.asarray(patch.rotation_world).T + np.asarray(patch.position_world)


def _sole_polygon_world(patch: ContactPatch, effector: EffectorConfig, lift: float) -> np.ndarray:
    corners = contact_points_world(patch, effector)
    return corners + lift * patch.normal_world


def planned_contact_markers(sequence: ContactSequence, config: RobotConfig,
                            frame_id: str = "world") -> list[Marker]:
    """Every placement of the sequence once, as an outline (ns ``planned``):
    planar soles as closed polygons, point contacts as small spheres."""
    markers: list[Marker] = []
    seen: list[tuple[str, np.ndarray]] = []
    for phase in sequence.phases:
        for patch in phase.contacts:
            position = np.asarray(patch.position_world, dtype=float)
            if any(name == patch.effector and np.allclose(position, p) for name, p in seen):
                continue
            seen.append((patch.effector, position))
            effector = config.effectors[patch.effector]
            color = effector_color(config, patch.effector, 0.45)
            if effector.kind == "planar":
                outline = _sole_polygon_world(patch, effector, 0.001)
                markers.append(Marker("planned", len(markers), MarkerType.LINE_STRIP, frame_id,
                                      scale=np.array([0.006, 0.0, 0.0]), color=color,
                                      points=np.vstack([outline, outline[:1]])))
            else:
                markers.append(Marker("planned", len(markers), MarkerType.SPHERE, frame_id, position=position,
                                      scale=np.full(3, 0.03), color=color))
    return markers


def active_contact_markers(sequence: ContactSequence, config: RobotConfig, time: float,
                           frame_id: str = "world") -> list[Marker]:
    """The contacts active at ``time`` [s from the sequence start], filled
    (ns ``active``): planar soles as two triangles, point contacts as spheres."""
    markers = []
    for index, patch in enumerate(sequence.phase_at(time).contacts):
        effector = config.effectors[patch.effector]
        color = effector_color(config, patch.effector, 0.9)
        if effector.kind == "planar":
            a, b, c, d = _sole_polygon_world(patch, effector, 0.003)
            markers.append(Marker("active", index, MarkerType.TRIANGLE_LIST, frame_id, scale=np.ones(3),
                                  color=color, points=np.array([a, b, c, a, c, d])))
        else:
            markers.append(Marker("active", index, MarkerType.SPHERE, frame_id,
                                  position=np.asarray(patch.position_world, dtype=float),
                                  scale=np.full(3, 0.06), color=color))
    return markers


def contact_markers(sequence: ContactSequence, config: RobotConfig, time: float,
                    frame_id: str = "world") -> list[Marker]:
    """Planned placements (outlines) and the contacts active at ``time`` (filled)."""
    return planned_contact_markers(sequence, config, frame_id) \
        + active_contact_markers(sequence, config, time, frame_id)


def cone_triangles(apex: np.ndarray, axis: np.ndarray, half_angle: float, height: float,
                   segments: int = 16) -> np.ndarray:
    """Side surface of a circular cone as a triangle list [m], shape (3 * segments, 3).

    Args:
        apex: Cone apex [m], shape (3,).
        axis: Unit axis (opening direction), shape (3,).
        half_angle: Half opening angle [rad].
        height: Length along the axis [m].
        segments: Triangles around the axis.
    """
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(axis, helper)
    u /= np.linalg.norm(u)
    v = np.cross(axis, u)
    angles = np.linspace(0.0, 2.0 * np.pi, segments + 1)
    radius = height * np.tan(half_angle)
    rim = apex + height * axis + radius * (np.cos(angles)[:, None] * u + np.sin(angles)[:, None] * v)
    triangles = np.empty((segments, 3, 3))
    triangles[:, 0] = apex
    triangles[:, 1] = rim[:-1]
    triangles[:, 2] = rim[1:]
    return triangles.reshape(-1, 3)


def friction_cone_markers(sequence: ContactSequence, config: RobotConfig, time: float,
                          height: float = 0.08, frame_id: str = "world") -> list[Marker]:
    """Friction cones of the contacts active at ``time``: one per contact
    point (the paper's point-force model), axis along the contact normal,
    half angle atan(mu) (ns ``friction_cones``)."""
    markers = []
    for patch in sequence.phase_at(time).contacts:
        effector = config.effectors[patch.effector]
        mu = patch.friction_coefficient if patch.friction_coefficient > 0 else config.default_friction
        for point in contact_points_world(patch, effector):
            markers.append(Marker("friction_cones", len(markers), MarkerType.TRIANGLE_LIST, frame_id,
                                  scale=np.ones(3), color=effector_color(config, patch.effector, 0.25),
                                  points=cone_triangles(point, patch.normal_world, float(np.arctan(mu)), height)))
    return markers


def force_markers(points_world: np.ndarray, forces_world: np.ndarray, newtons_per_metre: float = 1000.0,
                  min_force: float = 1.0, frame_id: str = "world",
                  color: np.ndarray | None = None) -> list[Marker]:
    """Contact forces as arrows from each contact point, length |f| /
    ``newtons_per_metre`` [m] (ns ``forces``); forces below ``min_force`` [N]
    are left out."""
    color = np.array([0.9, 0.1, 0.1, 1.0]) if color is None else color
    markers = []
    for point, force in zip(np.asarray(points_world, dtype=float), np.asarray(forces_world, dtype=float)):
        if np.linalg.norm(force) < min_force:
            continue
        markers.append(Marker("forces", len(markers), MarkerType.ARROW, frame_id,
                              scale=np.array([0.012, 0.025, 0.03]), color=color,
                              points=np.array([point, point + force / newtons_per_metre])))
    return markers


COM_REFERENCE_COLOR = np.array([0.1, 0.8, 0.2, 1.0])
COM_REALISED_COLOR = np.array([0.95, 0.75, 0.0, 1.0])


def com_markers(reference_com: np.ndarray | None, realised_com: np.ndarray | None,
                reference_trail: np.ndarray, realised_trail: np.ndarray,
                frame_id: str = "world") -> list[Marker]:
    """CoM reference (ns ``reference``, green) and realised CoM (ns
    ``realised``, yellow): a sphere at the current value (id 0) and the
    path so far (id 1)."""
    markers = []
    for ns, com, trail, color in (("reference", reference_com, reference_trail, COM_REFERENCE_COLOR),
                                  ("realised", realised_com, realised_trail, COM_REALISED_COLOR)):
        if com is not None:
            markers.append(Marker(ns, 0, MarkerType.SPHERE, frame_id, position=np.asarray(com, dtype=float),
                                  scale=np.full(3, 0.05), color=color))
        if len(trail) >= 2:
            markers.append(Marker(ns, 1, MarkerType.LINE_STRIP, frame_id, scale=np.array([0.008, 0.0, 0.0]),
                                  color=color, points=np.asarray(trail, dtype=float)))
    return markers


def terrain_markers(boxes: tuple[Box, ...] | list[Box], frame_id: str = "world") -> list[Marker]:
    """Stones, stairs and handrails as boxes (ns ``terrain``)."""
    return [Marker("terrain", i, MarkerType.CUBE, frame_id, position=np.asarray(box.center_world, dtype=float),
                   quaternion_xyzw=quaternion_from_rotation(box.rotation_world),
                   scale=np.asarray(box.size, dtype=float), color=np.array([0.55, 0.5, 0.45, 1.0]))
            for i, box in enumerate(boxes)]
