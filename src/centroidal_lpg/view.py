"""Browser replay of a recorded run, from the bag alone:

    python -m centroidal_lpg.view bags/<run> [--port 8080] [--host 127.0.0.1]

opens a local viser page (http://127.0.0.1:8080) that plays the run: the
robot's meshes moving (from ``markers/robot`` in the bag, or the URDF of
``/robot_description`` when its meshes resolve here), terrain boxes, contact
patches, friction cones, CoM reference against realised, force arrows.
Play, pause, scrub the time slider, change the speed, loop.

``--status-file PATH`` writes a JSON file with what was loaded and how many
browsers connected (the browser test reads it).
"""

from __future__ import annotations

import argparse
import json
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .viz.bag import RecordedScene, read_scene_bag
from .viz.markers import Marker, MarkerAction, MarkerType
from .viz.meshes import parse_visuals, visual_mesh

SPEEDS = ("0.1", "0.25", "0.5", "1", "2", "4")
FRAME_RATE = 30.0
"""Replay updates per second of wall time [Hz]."""
CAMERA_OFFSET = np.array([2.2, -3.0, 0.3])
"""Camera position relative to the look-at point [m]: front right of the robot, slightly above."""
CAMERA_TARGET_OFFSET = np.array([0.0, 0.0, -0.25])
"""Look-at point relative to the robot's base [m]: a little below the pelvis."""
CAMERA_FOV = np.deg2rad(40.0)
"""Vertical field of view [rad] (narrower than viser's default: the robot fills more of the view)."""


def _wxyz(quaternion_xyzw: np.ndarray) -> np.ndarray:
    x, y, z, w = quaternion_xyzw
    return np.array([w, x, y, z])


def _rgb(color: np.ndarray) -> tuple[int, int, int]:
    return tuple(int(round(255 * float(np.clip(c, 0.0, 1.0)))) for c in color[:3])


def _opacity(color: np.ndarray) -> float | None:
    return None if color[3] >= 0.999 else float(color[3])


@dataclass
class LinkMesh:
    """A mesh attached to a link: vertices in the link frame [m], faces, RGBA."""

    link: str
    vertices: np.ndarray
    faces: np.ndarray
    color: np.ndarray


def robot_meshes(scene: RecordedScene) -> tuple[list[LinkMesh], str]:
    """The robot's meshes and where they came from (``markers/robot``,
    ``robot_description`` or ``none``)."""
    from .viz.kinematics import transform_from_pose

    series = scene.markers.get("markers/robot", [])
    if series:
        meshes = []
        for marker in series[-1][1]:
            if marker.type != MarkerType.TRIANGLE_LIST or marker.action != MarkerAction.ADD:
                continue
            transform = transform_from_pose(marker.position, marker.quaternion_xyzw)
            vertices = marker.points @ transform[:3, :3].T + transform[:3, 3]
            meshes.append(LinkMesh(marker.frame_id, vertices, np.arange(len(vertices)).reshape(-1, 3),
                                   marker.color))
        return meshes, "markers/robot"
    meshes = []
    if scene.robot_description:
        for visual in parse_visuals(scene.robot_description):
            mesh = visual_mesh(visual)
            if mesh is None:
                continue
            transform = visual.transform_visual_to_link
            vertices = np.asarray(mesh.vertices) @ transform[:3, :3].T + transform[:3, 3]
            meshes.append(LinkMesh(visual.link, vertices, np.asarray(mesh.faces), visual.color))
    return meshes, "robot_description" if meshes else "none"


@dataclass
class Replay:
    """The replay state of one viser server.

    Attributes:
        scene: The recorded scene.
        server: ``viser.ViserServer``.
        world_poses: World placement of every TF frame per ``/tf`` message.
        status: What the status file reports.
    """

    scene: RecordedScene
    server: object
    world_poses: list[dict[str, np.ndarray]]
    status: dict = field(default_factory=dict)
    status_file: Path | None = None
    _link_handles: dict[str, object] = field(default_factory=dict)
    _marker_handles: dict[str, list[object]] = field(default_factory=dict)
    _shown_messages: dict[str, int] = field(default_factory=dict)
    _shown_index: int = -1
    _lock: threading.Lock = field(default_factory=threading.Lock)

    @property
    def times(self) -> np.ndarray:
        """Replay timeline: the ``/tf`` message times [s]."""
        return self.scene.times

    def base_position(self, index: int) -> np.ndarray:
        """World position of the TF tree's root link (the floating base) at
        ``/tf`` message ``index`` [m], shape (3,)."""
        roots = [child for child, (parent, _) in self.scene.tf[index][1].items() if parent == "world"]
        poses = self.world_poses[index]
        return poses[roots[0]][:3, 3].copy() if roots and roots[0] in poses else np.zeros(3)

    def write_status(self, **updates) -> None:
        self.status.update(updates)
        if self.status_file is not None:
            temporary = self.status_file.with_suffix(".tmp")
            temporary.write_text(json.dumps(self.status, indent=1))
            temporary.replace(self.status_file)

    def build_robot(self, opacity: float | None = None) -> None:
        """Add one frame per TF link and the meshes under them (``opacity``
        in [0, 1] overrides the meshes' own, e.g. to see the CoM inside)."""
        meshes, source = robot_meshes(self.scene)
        links = sorted({link for poses in self.world_poses[:1] for link in poses if link != "world"})
        for link in links:
            self._link_handles[link] = self.server.scene.add_frame(f"/robot/{link}", show_axes=False)
        drawn = 0
        for k, mesh in enumerate(meshes):
            if mesh.link not in self._link_handles:
                continue
            self.server.scene.add_mesh_simple(f"/robot/{mesh.link}/mesh_{k}", mesh.vertices, mesh.faces,
                                              color=_rgb(mesh.color),
                                              opacity=_opacity(mesh.color) if opacity is None else opacity)
            drawn += 1
        print(f"view: loaded {drawn} meshes for {len(links)} links from {source}", flush=True)
        self.write_status(links=len(links), meshes=drawn, mesh_source=source)

    def _draw_marker(self, name: str, marker: Marker):
        scene = self.server.scene
        color, opacity = _rgb(marker.color), _opacity(marker.color)
        if marker.type == MarkerType.TRIANGLE_LIST and len(marker.points) >= 3:
            points = marker.points[: len(marker.points) // 3 * 3]
            return scene.add_mesh_simple(name, points, np.arange(len(points)).reshape(-1, 3), color=color,
                                         opacity=opacity, side="double", position=marker.position,
                                         wxyz=_wxyz(marker.quaternion_xyzw))
        if marker.type == MarkerType.LINE_STRIP and len(marker.points) >= 2:
            segments = np.stack([marker.points[:-1], marker.points[1:]], axis=1)
            return scene.add_line_segments(name, segments, color, thickness=max(float(marker.scale[0]), 0.002),
                                           position=marker.position, wxyz=_wxyz(marker.quaternion_xyzw))
        if marker.type == MarkerType.SPHERE:
            return scene.add_icosphere(name, radius=float(marker.scale[0]) / 2, color=color, subdivisions=2,
                                       opacity=opacity, position=marker.position)
        if marker.type == MarkerType.CUBE:
            return scene.add_box(name, color=color, dimensions=marker.scale, opacity=opacity,
                                 position=marker.position, wxyz=_wxyz(marker.quaternion_xyzw))
        if marker.type == MarkerType.ARROW and len(marker.points) >= 2:
            return scene.add_arrows(name, marker.points[None, :2], color, shaft_radius=float(marker.scale[0]) / 2,
                                    head_radius=float(marker.scale[1]) / 2, head_length=float(marker.scale[2]))
        return None

    def _show_markers(self, topic: str, time_s: float) -> None:
        series = self.scene.markers.get(topic, [])
        if not series or topic == "markers/robot":
            return
        stamps = [t for t, _ in series]
        index = max(int(np.searchsorted(stamps, time_s + 1e-9, side="right")) - 1, 0)
        if self._shown_messages.get(topic) == index:
            return
        for handle in self._marker_handles.pop(topic, []):
            handle.remove()
        handles = []
        for marker in series[index][1]:
            if marker.action != MarkerAction.ADD:
                continue
            parent = f"/robot/{marker.frame_id}" if marker.frame_id in self._link_handles else "/markers"
            handle = self._draw_marker(f"{parent}/{topic.replace('/', '_')}/{marker.ns}_{marker.id}", marker)
            if handle is not None:
                handles.append(handle)
        self._marker_handles[topic] = handles
        self._shown_messages[topic] = index

    def show(self, time_s: float) -> None:
        """Draw the scene at ``time_s`` [s] (bag time)."""
        with self._lock:
            index = int(np.clip(np.searchsorted(self.times, time_s + 1e-9, side="right") - 1, 0,
                                len(self.times) - 1))
            with self.server.atomic():
                if index != self._shown_index:
                    for link, transform in self.world_poses[index].items():
                        handle = self._link_handles.get(link)
                        if handle is not None:
                            handle.position = transform[:3, 3]
                            handle.wxyz = _wxyz(_quaternion_xyzw(transform[:3, :3]))
                    self._shown_index = index
                for topic in self.scene.markers:
                    self._show_markers(topic, time_s)


def _quaternion_xyzw(rotation: np.ndarray) -> np.ndarray:
    from .contacts import quaternion_from_rotation

    return quaternion_from_rotation(rotation)


def open_replay(bag: Path, server, status_file: Path | None = None, robot_opacity: float | None = None) -> Replay:
    """Load a bag into a viser server: ground grid, robot, markers at the
    first frame, camera on the robot.

    Raises:
        FileNotFoundError: No bag at ``bag``.
        ValueError: The bag has no ``/tf`` message.
    """
    scene = read_scene_bag(bag)
    if not scene.tf:
        raise ValueError(f"{bag} has no /tf message: record the viz node (topics: {sorted(scene.topics)})")
    server.scene.set_up_direction("+z")
    replay = Replay(scene, server, scene.world_poses(), status_file=status_file)
    times = replay.times
    replay.write_status(bag=str(bag), url=f"http://127.0.0.1:{server.get_port()}", frames=len(times),
                        duration_s=float(times[-1] - times[0]), clients=0, camera_updates=0)
    server.scene.add_grid("/ground", width=12.0, height=12.0, cell_size=0.25, section_size=1.0)
    replay.build_robot(robot_opacity)
    look_at = replay.base_position(0) + CAMERA_TARGET_OFFSET
    server.initial_camera.fov = CAMERA_FOV
    server.initial_camera.look_at = look_at
    server.initial_camera.position = look_at + CAMERA_OFFSET
    replay.show(float(times[0]))
    return replay


def serve(bag: Path, host: str = "127.0.0.1", port: int = 8080, status_file: Path | None = None,
          paused: bool = False, duration_s: float | None = None) -> None:
    """Load a bag and serve its replay until interrupted (or ``duration_s``).

    Raises:
        FileNotFoundError: No bag at ``bag``.
        ValueError: The bag has no ``/tf`` message.
    """
    import viser

    if not Path(bag).exists():
        raise FileNotFoundError(f"no bag at {bag}")
    server = viser.ViserServer(host=host, port=port, verbose=False)
    try:
        replay = open_replay(Path(bag), server, status_file)
    except (FileNotFoundError, ValueError):
        server.stop()
        raise
    replay.write_status(url=f"http://{host}:{server.get_port()}")
    times = replay.times
    gui = server.gui
    gui.add_markdown(f"**{bag.name}**: {len(times)} frames, {times[-1] - times[0]:.2f} s")
    playing = gui.add_checkbox("Play", initial_value=not paused)
    slider = gui.add_slider("Time [s]", min=float(times[0]), max=float(times[-1]),
                            step=float(max(np.median(np.diff(times)) if len(times) > 1 else 0.01, 1e-3)),
                            initial_value=float(times[0]))
    speed = gui.add_dropdown("Speed", SPEEDS, initial_value="1")
    loop = gui.add_checkbox("Loop", initial_value=True)
    slider.on_update(lambda _: replay.show(slider.value))

    def on_connect(client) -> None:
        replay.write_status(clients=replay.status["clients"] + 1)

        @client.camera.on_update
        def _(_camera) -> None:  # the page rendered and reported its camera
            replay.write_status(camera_updates=replay.status["camera_updates"] + 1)

    server.on_client_connect(on_connect)
    print(f"view: serving {replay.status['url']} ({len(times)} frames); Ctrl+C stops", flush=True)
    replay.write_status(ready=True)
    started = time.monotonic()
    last = time.monotonic()
    try:
        while duration_s is None or time.monotonic() - started < duration_s:
            time.sleep(1.0 / FRAME_RATE)
            now = time.monotonic()
            elapsed, last = now - last, now
            if not playing.value:
                continue
            t = slider.value + elapsed * float(speed.value)
            if t > times[-1]:
                if loop.value:
                    t = float(times[0])
                else:
                    t, playing.value = float(times[-1]), False
            slider.value = float(t)
            replay.show(float(t))
    except KeyboardInterrupt:
        pass
    finally:
        server.stop()


def main(argv: list[str] | None = None) -> int:
    """Command line: ``python -m centroidal_lpg.view bags/<run>``."""
    parser = argparse.ArgumentParser(description="Replay a recorded run in the browser (viser).")
    parser.add_argument("bag", type=Path, help="bag folder (or its .mcap file)")
    parser.add_argument("--port", type=int, default=8080)
    parser.add_argument("--host", default="127.0.0.1", help="address to serve on (default: this machine only)")
    parser.add_argument("--status-file", type=Path, default=None, help="JSON status for scripts and tests")
    parser.add_argument("--paused", action="store_true", help="start paused at the first frame")
    parser.add_argument("--duration", type=float, default=None, help="stop after this many seconds")
    args = parser.parse_args(argv)
    try:
        serve(args.bag, args.host, args.port, args.status_file, args.paused, args.duration)
    except (FileNotFoundError, ValueError) as error:
        print(f"view: {error}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
