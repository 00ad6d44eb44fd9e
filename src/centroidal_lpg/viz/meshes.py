"""Robot geometry for display: the URDF's visuals, mesh URIs that resolve on
another machine, and the meshes embedded in the bag as marker triangles.

Two ways a bag shows the robot elsewhere:

* ``/robot_description`` carries the URDF with ``package://`` URIs rewritten
  to ``file://`` paths of this machine (Foxglove desktop draws them when the
  files are there; see docs/visualization.md for other machines);
* ``markers/robot`` carries every link's visual mesh, decimated, as a
  TRIANGLE_LIST marker locked to the link's TF frame: it needs no file at
  all, so Foxglove and ``centroidal_lpg.view`` show the robot from the bag
  alone.
"""

from __future__ import annotations

import functools
import os
import re
import xml.etree.ElementTree as ElementTree
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..contacts import quaternion_from_rotation, rotation_from_rpy
from ..robot import example_robot_data_dir
from .markers import Marker, MarkerType

DEFAULT_LINK_COLOR = np.array([0.7, 0.7, 0.72, 1.0])


@dataclass(frozen=True)
class LinkVisual:
    """One ``<visual>`` of a URDF link.

    Attributes:
        link: Link name (its TF frame).
        transform_visual_to_link: Visual origin in the link frame, shape (4, 4).
        geometry: ``mesh``, ``box``, ``cylinder`` or ``sphere``.
        uri: Mesh URI as written in the URDF (``mesh`` only).
        scale: Mesh scale per axis, shape (3,).
        size: Box extents [m] / (radius, length) of a cylinder / (radius,) of a sphere.
        color: RGBA in [0, 1], shape (4,).
    """

    link: str
    transform_visual_to_link: np.ndarray
    geometry: str
    uri: str
    scale: np.ndarray
    size: np.ndarray
    color: np.ndarray


def _floats(text: str | None, default: list[float]) -> np.ndarray:
    return np.array([float(v) for v in text.split()]) if text else np.array(default, dtype=float)


def parse_visuals(urdf_text: str) -> list[LinkVisual]:
    """Every visual of a URDF, in document order."""
    root = ElementTree.fromstring(urdf_text)
    named_colors = {}
    for material in root.findall("material"):
        color = material.find("color")
        if color is not None:
            named_colors[material.get("name")] = _floats(color.get("rgba"), [0.7, 0.7, 0.7, 1.0])
    visuals = []
    for link in root.findall("link"):
        for visual in link.findall("visual"):
            origin = visual.find("origin")
            transform = np.eye(4)
            if origin is not None:
                transform[:3, :3] = rotation_from_rpy(*_floats(origin.get("rpy"), [0, 0, 0]))
                transform[:3, 3] = _floats(origin.get("xyz"), [0, 0, 0])
            color = DEFAULT_LINK_COLOR
            material = visual.find("material")
            if material is not None:
                inline = material.find("color")
                if inline is not None:
                    color = _floats(inline.get("rgba"), list(DEFAULT_LINK_COLOR))
                else:
                    color = named_colors.get(material.get("name"), DEFAULT_LINK_COLOR)
            geometry = visual.find("geometry")
            if geometry is None or len(geometry) == 0:
                continue
            shape = geometry[0]
            uri, scale, size = "", np.ones(3), np.zeros(0)
            if shape.tag == "mesh":
                uri = shape.get("filename", "")
                scale = _floats(shape.get("scale"), [1, 1, 1])
            elif shape.tag == "box":
                size = _floats(shape.get("size"), [0.1, 0.1, 0.1])
            elif shape.tag == "cylinder":
                size = np.array([float(shape.get("radius", 0.05)), float(shape.get("length", 0.1))])
            elif shape.tag == "sphere":
                size = np.array([float(shape.get("radius", 0.05))])
            else:
                continue
            visuals.append(LinkVisual(link.get("name"), transform, shape.tag, uri, scale, size, np.asarray(color)))
    return visuals


def package_search_roots() -> list[Path]:
    """Folders that hold ROS packages by name: example-robot-data's ``share``,
    then ``ROS_PACKAGE_PATH`` entries, then ``<AMENT_PREFIX_PATH>/share``."""
    roots = [example_robot_data_dir().parent.parent]
    roots += [Path(p) for p in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if p]
    roots += [Path(p) / "share" for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    return roots


def resolve_mesh_uri(uri: str, roots: list[Path] | None = None) -> Path | None:
    """Local file of a mesh URI (``package://``, ``file://`` or a path), or None.

    A ``file://`` path that does not exist here (a bag recorded on another
    machine) is looked up again by its part after ``/share/``, as a package.
    """
    roots = package_search_roots() if roots is None else roots
    if uri.startswith("package://"):
        relative = uri[len("package://"):]
    else:
        path = Path(uri[len("file://"):] if uri.startswith("file://") else uri)
        if path.is_file():
            return path
        if "/share/" not in path.as_posix():
            return None
        relative = path.as_posix().rsplit("/share/", 1)[1]
    for root in roots:
        candidate = root / relative
        if candidate.is_file():
            return candidate
    return None


def robot_description(urdf_path: Path) -> str:
    """URDF text with every ``package://`` URI that resolves here rewritten
    to an absolute ``file://`` URI (what Foxglove desktop and RViz load
    without a ROS package path)."""
    roots = package_search_roots()

    def rewrite(match: re.Match) -> str:
        path = resolve_mesh_uri(match.group(1), roots)
        return f'filename="{path.resolve().as_uri()}"' if path is not None else match.group(0)

    return re.sub(r'filename="(package://[^"]+)"', rewrite, Path(urdf_path).read_text())


def visual_mesh(visual: LinkVisual, max_faces: int = 600):
    """Triangle mesh of a visual in its own frame (scale applied, decimated
    towards ``max_faces`` triangles), or None when its file is missing.

    Quadric decimation stalls on non-manifold meshes (TALOS's torso keeps
    ~500 of 24k triangles for a target of 100); the result is then larger
    than the target.

    Returns:
        ``trimesh.Trimesh`` or None.
    """
    import trimesh

    if visual.geometry == "mesh":
        path = resolve_mesh_uri(visual.uri)
        if path is None:
            return None
        mesh = trimesh.load(str(path), force="mesh")
        # apply_transform re-orders faces when a negative scale mirrors the mesh.
        mesh.apply_transform(np.diag([*visual.scale, 1.0]))
        for _ in range(4):  # each pass gets further on meshes where one pass stalls
            if len(mesh.faces) <= max_faces:
                break
            mesh = mesh.simplify_quadric_decimation(face_count=max_faces, aggression=10)
        return mesh
    if visual.geometry == "box":
        return trimesh.creation.box(extents=visual.size)
    if visual.geometry == "cylinder":
        return trimesh.creation.cylinder(radius=visual.size[0], height=visual.size[1], sections=16)
    return trimesh.creation.icosphere(subdivisions=1, radius=visual.size[0])


def robot_mesh_markers(urdf_text: str, max_faces: int = 600) -> list[Marker]:
    """Every link visual as a TRIANGLE_LIST marker in its link's frame
    (ns ``robot``, frame-locked), so a bag shows the robot with no mesh file."""
    return list(_robot_mesh_markers(urdf_text, max_faces))


@functools.lru_cache(maxsize=4)
def _robot_mesh_markers(urdf_text: str, max_faces: int) -> tuple[Marker, ...]:
    # Loading and decimating TALOS's meshes takes ~1 s: once per process.
    markers = []
    for visual in parse_visuals(urdf_text):
        mesh = visual_mesh(visual, max_faces)
        if mesh is None:
            continue
        transform = visual.transform_visual_to_link
        markers.append(Marker("robot", len(markers), MarkerType.TRIANGLE_LIST, visual.link,
                              position=transform[:3, 3].copy(),
                              quaternion_xyzw=quaternion_from_rotation(transform[:3, :3]),
                              scale=np.ones(3), color=np.asarray(visual.color, dtype=float),
                              points=np.asarray(mesh.vertices)[np.asarray(mesh.faces)].reshape(-1, 3),
                              frame_locked=True))
    return tuple(markers)
