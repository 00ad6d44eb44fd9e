"""Benchmark of the scene building and scene bags (issue 8).

    python tests/benchmarks/bench_viz.py

On TALOS following the whole-body IK on flat_walk's quasi-static reference
(wb_ik, 100 Hz): time of one scene frame (TF of every link + realised CoM;
and with the contact / cone / force / CoM markers), of the latched content
(URDF, static TF, decimated meshes), of writing and reading the scene bag,
and the bag's size. Medians over the frames. Writes
tests/benchmarks/results/viz.json.
"""

from __future__ import annotations

import json
import platform
import tempfile
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from centroidal_lpg.viz.bag import read_scene_bag, write_motion_bag
from centroidal_lpg.viz.ik_bag import ik_motion
from centroidal_lpg.viz.meshes import _robot_mesh_markers
from centroidal_lpg.viz.scene import SceneBuilder, forces_from_state

RESULTS = Path(__file__).resolve().parent / "results" / "viz.json"


def main() -> None:
    robot, scenario, times, q, reference = ik_motion("flat_walk", dt=0.01)
    builder = SceneBuilder(robot)
    start = time.perf_counter()
    builder.robot_description()
    builder.static_tf()
    static = builder.static_markers(scenario.terrain)
    latched_s = time.perf_counter() - start
    triangles = sum(len(m.points) // 3 for m in static["markers/robot"])
    builder.set_sequence(scenario.sequence)
    timings: dict[str, list[float]] = {"tf_only": [], "with_markers": []}
    for t, q_t in tqdm(list(zip(times, q)), desc="scene frames", leave=False):
        state = reference.state_at(t)
        forces = forces_from_state(state, scenario.sequence, robot)
        for key, with_markers in (("tf_only", False), ("with_markers", True)):
            begin = time.perf_counter()
            builder.frame(t, q_t, state.com, forces, with_markers)
            timings[key].append(time.perf_counter() - begin)
    with tempfile.TemporaryDirectory() as folder:
        bag = Path(folder) / "run"
        _robot_mesh_markers.cache_clear()
        begin = time.perf_counter()
        write_motion_bag(bag, robot, scenario.sequence, times, q, reference, scenario.terrain)
        write_s = time.perf_counter() - begin
        size = sum(f.stat().st_size for f in bag.iterdir())
        begin = time.perf_counter()
        scene = read_scene_bag(bag)
        scene.world_poses()
        read_s = time.perf_counter() - begin
    duration = float(times[-1] - times[0])
    rows = [
        ("scene frame, TF + CoM [ms] (median)", 1e3 * float(np.median(timings["tf_only"]))),
        ("scene frame, with markers [ms] (median)", 1e3 * float(np.median(timings["with_markers"]))),
        ("latched content (URDF, static TF, meshes) [s]", latched_s),
        ("robot mesh triangles in markers/robot", float(triangles)),
        ("write bag [s per s of motion]", write_s / duration),
        ("read bag + world poses [s per s of motion]", read_s / duration),
        ("bag size [MB per s of motion]", size / 1e6 / duration),
    ]
    print(f"flat_walk, TALOS, {len(times)} frames at 100 Hz, {duration:.2f} s")
    for name, value in rows:
        print(f"  {name:<48} {value:10.3f}")
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps({
        "command": "python tests/benchmarks/bench_viz.py", "machine": platform.platform(),
        "frames": len(times), "duration_s": duration, "results": dict(rows)}, indent=1))
    print(f"wrote {RESULTS}")


if __name__ == "__main__":
    main()
