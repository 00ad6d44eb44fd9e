"""PNG frames of a recorded run, rendered headless from the same scene as
the browser replay, and the CoM tracking plot:

    python -m centroidal_lpg.viz.render bags/<run> --out docs/img/ [--frames 4]
        [--times 0.5 2.0] [--name flat_walk] [--width 1024 --height 640]

writes ``<name>_t<seconds>.png`` for each frame (viser scene in headless
Chromium, camera on the robot's base) and ``<name>_com.png`` (CoM reference
against realised, from ``markers/com``). Needs Debian's ``chromium``
(``make browser-deps``); ``--plots-only`` skips the frames.
"""

from __future__ import annotations

import argparse
import socket
import sys
import time
from pathlib import Path

import numpy as np

from .bag import RecordedScene, read_scene_bag
from .markers import MarkerAction, MarkerType


def frame_times(scene: RecordedScene, count: int) -> np.ndarray:
    """``count`` evenly spaced times over the run [s from its start]."""
    times = scene.times
    return np.linspace(0.0, float(times[-1] - times[0]), count)


def com_series(scene: RecordedScene) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """CoM spheres of ``markers/com`` per namespace (``reference``,
    ``realised``): (times [s], positions [m] (N, 3))."""
    series: dict[str, tuple[list[float], list[np.ndarray]]] = {}
    for time_s, markers in scene.markers.get("markers/com", []):
        for marker in markers:
            if marker.type == MarkerType.SPHERE and marker.action == MarkerAction.ADD:
                times, points = series.setdefault(marker.ns, ([], []))
                times.append(time_s)
                points.append(marker.position)
    return {ns: (np.array(t), np.array(p)) for ns, (t, p) in series.items()}


def plot_com(scene: RecordedScene, path: Path, title: str) -> Path | None:
    """CoM reference vs realised: x, y, z over time and the tracking error.
    Returns None when the bag has no CoM markers."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    series = com_series(scene)
    if not series:
        return None
    start = scene.times[0] if len(scene.times) else 0.0
    figure, axes = plt.subplots(4, 1, figsize=(8, 8), sharex=True)
    styles = {"reference": ("tab:green", "--", "reference"), "realised": ("tab:orange", "-", "realised (IK)")}
    for ns, (times, points) in series.items():
        color, line, label = styles.get(ns, ("tab:blue", "-", ns))
        for axis in range(3):
            axes[axis].plot(times - start, points[:, axis], line, color=color, label=label)
    for axis, name in enumerate("xyz"):
        axes[axis].set_ylabel(f"CoM {name} [m]")
        axes[axis].grid(alpha=0.3)
    axes[0].legend(loc="best")
    if {"reference", "realised"} <= set(series):
        (t_ref, p_ref), (t_real, p_real) = series["reference"], series["realised"]
        common, i_ref, i_real = np.intersect1d(np.round(t_ref, 6), np.round(t_real, 6), return_indices=True)
        error = np.linalg.norm(p_ref[i_ref] - p_real[i_real], axis=1) * 1000.0
        axes[3].plot(common - start, error, color="tab:red")
        axes[3].set_title(f"tracking error: median {np.median(error):.1f} mm, max {error.max():.1f} mm",
                          fontsize=9)
    axes[3].set_ylabel("|error| [mm]")
    axes[3].set_xlabel("time [s]")
    axes[3].grid(alpha=0.3)
    figure.suptitle(title)
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def render_frames(bag: Path, out: Path, name: str, times: np.ndarray | None = None, count: int = 4,
                  width: int = 1024, height: int = 640, robot_opacity: float | None = 0.7) -> list[Path]:
    """Render frames of a bag to PNG with viser in headless Chromium.

    Args:
        bag: Bag folder.
        out: Output folder.
        name: File name prefix.
        times: Times from the run start [s]; None for ``count`` evenly spaced.
        count: Frames when ``times`` is None.
        width: Image width [px].
        height: Image height [px].
        robot_opacity: Robot mesh opacity (None: the URDF's), below 1 so
            the CoM spheres inside the robot show.

    Returns:
        The PNG paths.

    Raises:
        FileNotFoundError: No bag, or Chromium is not installed.
    """
    import viser

    from ..view import CAMERA_FOV, CAMERA_OFFSET, CAMERA_TARGET_OFFSET, open_replay
    from .browser import HeadlessPage

    server = viser.ViserServer(host="127.0.0.1", port=_free_port(), verbose=False)
    paths = []
    try:
        replay = open_replay(Path(bag), server, robot_opacity=robot_opacity)
        start = float(replay.times[0])
        times = frame_times(replay.scene, count) if times is None else np.asarray(times, dtype=float)
        connected = []
        server.on_client_connect(lambda client: connected.append(client))
        with HeadlessPage(width, height) as page:
            page.open(f"http://127.0.0.1:{server.get_port()}", lambda: bool(connected), settle_s=1.0)
            client = connected[0]
            # A picture, not a page: no control panel, no "software WebGL" notice.
            page.add_style(".mantine-Notifications-root, .mantine-Paper-root { display: none !important; }")
            for t in times:
                replay.show(start + float(t))
                index = int(np.clip(np.searchsorted(replay.times, start + t, side="right") - 1, 0,
                                    len(replay.times) - 1))
                look_at = replay.base_position(index) + CAMERA_TARGET_OFFSET
                client.camera.fov = CAMERA_FOV
                client.camera.up_direction = (0.0, 0.0, 1.0)
                client.camera.position = look_at + CAMERA_OFFSET
                client.camera.look_at = look_at
                server.flush()
                time.sleep(1.0)
                paths.append(page.screenshot(Path(out) / f"{name}_t{t:05.2f}.png"))
                print(f"render: {paths[-1]}", flush=True)
    finally:
        server.stop()
    return paths


def main(argv: list[str] | None = None) -> int:
    """Command line (see the module docstring)."""
    parser = argparse.ArgumentParser(description="Render PNG frames and the CoM plot of a recorded run.")
    parser.add_argument("bag", type=Path)
    parser.add_argument("--out", type=Path, default=Path("docs/img"))
    parser.add_argument("--name", default="", help="file prefix (default: the bag folder's name)")
    parser.add_argument("--frames", type=int, default=4, help="evenly spaced frames (without --times)")
    parser.add_argument("--times", type=float, nargs="*", default=None, help="frame times from the start [s]")
    parser.add_argument("--width", type=int, default=1024)
    parser.add_argument("--height", type=int, default=640)
    parser.add_argument("--plots-only", action="store_true", help="only the CoM plot (no Chromium needed)")
    args = parser.parse_args(argv)
    name = args.name or args.bag.resolve().name
    try:
        scene = read_scene_bag(args.bag)
    except FileNotFoundError as error:
        print(f"render: {error}", file=sys.stderr)
        return 2
    plot = plot_com(scene, args.out / f"{name}_com.png", f"{name}: CoM reference vs realised")
    print(f"render: {plot}" if plot else "render: no markers/com in the bag: no CoM plot", flush=True)
    if not args.plots_only:
        try:
            render_frames(args.bag, args.out, name, args.times, args.frames, args.width, args.height)
        except (FileNotFoundError, ValueError) as error:
            print(f"render: {error}", file=sys.stderr)
            return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
