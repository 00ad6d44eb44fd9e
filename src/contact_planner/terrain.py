"""Terrain: convex planar contact surfaces in the world frame, validated.

A surface is a convex polygon (vertices in order, either winding) on a
plane, with a friction coefficient and the effectors allowed on it. Its
normal points out of the environment: upwards for any surface that is not
vertical, by the right-hand rule of the vertex order for a vertical one (a
wall, the side of a handrail).

Every check raises :class:`TerrainError` with what is wrong, where
(``surfaces[3].vertices[2]``) and why, so a node can report it like a
refused plan.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Iterable, Sequence

import numpy as np

from centroidal_lpg.exceptions import LpgError

MAX_SURFACES = 256
"""Most surfaces a terrain may hold (the MILP has one binary per step and surface)."""
MAX_VERTICES = 32
"""Most vertices of one polygon."""
PLANARITY_TOLERANCE = 1e-3
"""Largest distance of a vertex from the surface's best-fit plane [m]."""
MIN_EDGE = 1e-4
"""Shortest polygon edge [m]: shorter ones are repeated vertices."""
VERTICAL_NORMAL_Z = 1e-3
"""A surface whose normal has |z| below this is vertical (normal by winding)."""


class TerrainError(LpgError):
    """A terrain cannot be used.

    Attributes:
        what: Machine-readable kind: ``empty``, ``non_finite``, ``non_planar``,
            ``non_convex``, ``degenerate``, ``too_many_vertices``,
            ``too_many_surfaces``, ``bad_friction``, ``unknown_effector``,
            ``bad_field``.
        where: Dotted path of the offending field, e.g. ``surfaces[2].vertices``.
        why: Explanation for people, with the offending values.
    """

    def __init__(self, what: str, where: str, why: str) -> None:
        super().__init__(f"[{what}] {where}: {why}" if where else f"[{what}] {why}")
        self.what = what
        self.where = where
        self.why = why


@dataclass(frozen=True)
class Surface:
    """One convex planar contact surface.

    Attributes:
        vertices_world: Polygon vertices in the world frame [m], shape (V, 3),
            counter-clockwise about :attr:`normal_world` (made so by
            :func:`make_surface`).
        friction: Coulomb friction coefficient [-]; 0 means the robot's default.
        effectors: Effectors allowed on it; empty means every effector.
        name: Label for people and markers.
    """

    vertices_world: np.ndarray
    friction: float = 0.0
    effectors: tuple[str, ...] = ()
    name: str = ""

    @cached_property
    def normal_world(self) -> np.ndarray:
        """Unit normal out of the environment, shape (3,)."""
        return _newell_normal(self.vertices_world)

    @cached_property
    def offset(self) -> float:
        """Plane offset d of n . x = d [m]."""
        return float(self.normal_world @ self.vertices_world.mean(axis=0))

    @cached_property
    def edge_inequalities(self) -> tuple[np.ndarray, np.ndarray]:
        """(G, h) with G x <= h for the points of the prism over the polygon,
        G (V, 3) unit in-plane outward edge normals, h (V,) [m]."""
        vertices = self.vertices_world
        edges = np.roll(vertices, -1, axis=0) - vertices
        outward = np.cross(edges, self.normal_world)  # counter-clockwise about n: edge x n points out
        outward /= np.linalg.norm(outward, axis=1, keepdims=True)
        return outward, np.einsum("ij,ij->i", outward, vertices)

    @property
    def centroid_world(self) -> np.ndarray:
        """Mean of the vertices [m], shape (3,)."""
        return self.vertices_world.mean(axis=0)

    def allows(self, effector: str) -> bool:
        """``effector`` may make contact here."""
        return not self.effectors or effector in self.effectors

    def contains(self, point_world: np.ndarray, margin: float = 0.0, tolerance: float = 1e-6) -> bool:
        """``point_world`` [m] lies on the plane and at least ``margin`` [m] inside every edge."""
        g, h = self.edge_inequalities
        point = np.asarray(point_world, float)
        return bool(abs(self.normal_world @ point - self.offset) <= tolerance
                    and np.all(g @ point <= h - margin + tolerance))


@dataclass(frozen=True)
class Terrain:
    """A validated set of surfaces.

    Attributes:
        surfaces: The surfaces, in input order (indices are kept in errors and plans).
    """

    surfaces: tuple[Surface, ...] = field(default_factory=tuple)

    def for_effector(self, effector: str) -> list[int]:
        """Indices of the surfaces ``effector`` may use."""
        return [index for index, surface in enumerate(self.surfaces) if surface.allows(effector)]


def _newell_normal(vertices: np.ndarray) -> np.ndarray:
    # Newell's method: the area-weighted normal of a (near) planar polygon, by the winding
    following = np.roll(vertices, -1, axis=0)
    normal = np.cross(vertices, following).sum(axis=0)
    return normal / np.linalg.norm(normal)


def make_surface(vertices: Any, friction: float = 0.0, effectors: Iterable[str] = (), name: str = "",
                 where: str = "surface", known_effectors: Sequence[str] | None = None) -> Surface:
    """A validated surface; vertices reordered counter-clockwise about the normal.

    Args:
        vertices: Polygon vertices in order [m], shape (V, 3).
        friction: Friction coefficient [-], >= 0 (0: the robot's default).
        effectors: Allowed effectors (empty: all).
        name: Label.
        where: Path of this surface in its container, for errors.
        known_effectors: The robot's effectors; names outside are refused (None: not checked).

    Raises:
        TerrainError: What, where and why.
    """
    try:
        array = np.asarray(vertices, dtype=float)
    except (TypeError, ValueError) as error:
        raise TerrainError("bad_field", f"{where}.vertices", f"not a list of [x, y, z] ({error})") from None
    if array.size == 0:
        raise TerrainError("empty", f"{where}.vertices", "the polygon has no vertex")
    if array.ndim != 2 or array.shape[1] != 3:
        raise TerrainError("bad_field", f"{where}.vertices",
                           f"vertices must be [x, y, z] each, got shape {array.shape}")
    bad = np.flatnonzero(~np.all(np.isfinite(array), axis=1))
    if bad.size:
        raise TerrainError("non_finite", f"{where}.vertices[{bad[0]}]",
                           f"vertex is not finite: {array[bad[0]].tolist()}")
    if len(array) > MAX_VERTICES:
        raise TerrainError("too_many_vertices", f"{where}.vertices", f"{len(array)} vertices, at most {MAX_VERTICES}")
    if len(array) < 3:
        raise TerrainError("degenerate", f"{where}.vertices", f"a polygon needs 3 vertices, got {len(array)}")
    edges = np.roll(array, -1, axis=0) - array
    short = np.flatnonzero(np.linalg.norm(edges, axis=1) < MIN_EDGE)
    if short.size:
        raise TerrainError("degenerate", f"{where}.vertices[{short[0]}]",
                           f"vertices {short[0]} and {(short[0] + 1) % len(array)} coincide")
    centred = array - array.mean(axis=0)
    _, spread, axes = np.linalg.svd(centred)
    if spread[1] < MIN_EDGE:
        raise TerrainError("degenerate", f"{where}.vertices", "the vertices are collinear (no area)")
    normal = axes[2]  # of the best-fit plane
    area = 0.5 * np.cross(array, np.roll(array, -1, axis=0)).sum(axis=0) @ normal
    if abs(area) < MIN_EDGE ** 2:
        raise TerrainError("non_convex", f"{where}.vertices", "the polygon crosses itself (it encloses no area)")
    normal = normal * np.sign(area)  # counter-clockwise about it
    distance = np.abs(centred @ normal)
    if distance.max() > PLANARITY_TOLERANCE:
        worst = int(distance.argmax())
        raise TerrainError("non_planar", f"{where}.vertices[{worst}]",
                           f"vertex is {distance[worst] * 1e3:.1f} mm off the polygon's plane "
                           f"(at most {PLANARITY_TOLERANCE * 1e3:.1f} mm)")
    # convex and simple: every turn has the winding's sign and the turns add up to one revolution
    turns = np.cross(edges, np.roll(edges, -1, axis=0)) @ normal
    if np.any(turns <= 0.0):
        corner = (int(np.flatnonzero(turns <= 0.0)[0]) + 1) % len(array)
        raise TerrainError("non_convex", f"{where}.vertices[{corner}]",
                           "the polygon turns the other way (or goes straight) at this vertex")
    following = np.roll(edges, -1, axis=0)
    angles = np.arctan2(turns, np.einsum("ij,ij->i", edges, following))
    if abs(angles.sum() - 2.0 * np.pi) > 1e-6:
        raise TerrainError("non_convex", f"{where}.vertices",
                           f"the polygon winds {angles.sum() / (2 * np.pi):.2f} times (it crosses itself)")
    if abs(normal[2]) >= VERTICAL_NORMAL_Z and normal[2] < 0.0:
        array = array[::-1].copy()  # counter-clockwise seen from above
    friction = float(friction)
    if not np.isfinite(friction) or friction < 0.0:
        raise TerrainError("bad_friction", f"{where}.friction", f"must be finite and >= 0, got {friction}")
    names = tuple(str(e) for e in effectors)
    if known_effectors is not None:
        for k, effector in enumerate(names):
            if effector not in known_effectors:
                raise TerrainError("unknown_effector", f"{where}.effectors[{k}]",
                                   f"unknown effector '{effector}'; the robot has {', '.join(known_effectors)}")
    array.setflags(write=False)
    return Surface(array, friction, names, str(name))


def make_terrain(surfaces: Sequence[Surface | dict[str, Any]],
                 known_effectors: Sequence[str] | None = None) -> Terrain:
    """A validated terrain from surfaces or dicts ``{vertices, friction | mu, effectors, name}``.

    Raises:
        TerrainError: ``empty`` (no surface), ``too_many_surfaces``, or what
            :func:`make_surface` finds, with the surface's index.
    """
    if len(surfaces) == 0:
        raise TerrainError("empty", "surfaces", "the terrain has no surface")
    if len(surfaces) > MAX_SURFACES:
        raise TerrainError("too_many_surfaces", "surfaces", f"{len(surfaces)} surfaces, at most {MAX_SURFACES}")
    made = []
    for index, item in enumerate(surfaces):
        where = f"surfaces[{index}]"
        if isinstance(item, Surface):
            item = {"vertices": item.vertices_world, "friction": item.friction,
                    "effectors": item.effectors, "name": item.name}
        if not isinstance(item, dict) or "vertices" not in item:
            raise TerrainError("bad_field", where, "a surface needs 'vertices'")
        made.append(make_surface(item["vertices"], item.get("friction", item.get("mu", 0.0)),
                                 item.get("effectors", ()) or (), item.get("name", ""), where, known_effectors))
    return Terrain(tuple(made))


def box_top(center_world: Sequence[float], rotation_world: np.ndarray, size: Sequence[float],
            friction: float = 0.0, effectors: Iterable[str] = (), name: str = "") -> Surface:
    """The top face of an oriented box (a stair, a stone) as a surface.

    Args:
        center_world: Box centre [m].
        rotation_world: Box orientation, shape (3, 3).
        size: Full extents along the box axes [m].
    """
    half = np.asarray(size, float) / 2.0
    corners = np.array([[half[0], half[1], half[2]], [-half[0], half[1], half[2]],
                        [-half[0], -half[1], half[2]], [half[0], -half[1], half[2]]])
    vertices = corners @ np.asarray(rotation_world, float).T + np.asarray(center_world, float)
    return make_surface(vertices, friction, effectors, name)
