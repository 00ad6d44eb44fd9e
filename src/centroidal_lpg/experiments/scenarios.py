"""Builders of the paper's experiment scenarios (Sec. VI), written to
``config/scenarios/<name>.yaml`` by ``python -m centroidal_lpg.experiments
scenarios``; the YAML files are what everything else loads.

Timings follow the paper where it gives them; choices it leaves open are
stated in each builder's docstring and in docs/experiments.md.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable

import numpy as np
import yaml

from ..robot import CONFIG_DIR

FOOT_Y = 0.085
"""TALOS lateral sole position at rest [m]."""

TALOS_START = {"left_sole": {"xyz": [0.0, FOOT_Y, 0.0]}, "right_sole": {"xyz": [0.0, -FOOT_Y, 0.0]}}


def _round(values) -> list[float]:
    return [round(float(v), 6) for v in values]


def _step(effector: str, xyz, **extra: Any) -> dict[str, Any]:
    return {"effector": effector, "xyz": _round(xyz), **extra}


def exp1_long_steps(stride: float = 0.9) -> dict[str, Any]:
    """Exp. 1: four steps of ``stride`` [m] (the distance each foot travels)
    on flat ground, rest to rest, 8 s: the first and last steps are half
    strides (the feet start and end side by side); 1.2 s single and 0.4 s
    double supports, 1 s at rest at both ends."""
    half = stride / 2.0
    steps = [_step("right_sole", [half, -FOOT_Y, 0.0]), _step("left_sole", [stride, FOOT_Y, 0.0]),
             _step("right_sole", [stride + half, -FOOT_Y, 0.0]), _step("left_sole", [stride + half, FOOT_Y, 0.0])]
    return {"name": "exp1_long_steps", "robot": "talos",
            "description": f"Paper Exp. 1: TALOS walks {stride:.1f} m strides on flat ground, rest to rest, 8 s.",
            "initial_duration": 1.0, "final_duration": 1.0, "swing_duration": 1.2, "support_duration": 0.4,
            "start": TALOS_START, "steps": steps,
            "terrain": [{"xyz": [0.7, 0.0, -0.025], "size": [2.4, 1.0, 0.05]}]}


def _stairs_terrain(count: int, rise: float, tread: float, width: float = 0.8) -> list[dict[str, Any]]:
    """Stair blocks from the ground to each tread; tread k is centred on x = k * tread."""
    boxes = [{"xyz": [0.0, 0.0, -0.025], "size": [tread + 0.4, width, 0.05]}]
    for k in range(1, count + 1):
        boxes.append({"xyz": _round([k * tread, 0.0, k * rise / 2.0]), "size": _round([tread, width, k * rise])})
    return boxes


def exp2_stairs(count: int = 6, rise: float = 0.10, tread: float = 0.30) -> dict[str, Any]:
    """Exp. 2: ``count`` stairs of ``rise`` x ``tread`` [m], both feet on
    each tread (right first), 1.4 s single and 0.2 s double supports, 2 s at
    rest at the start and 3 s at the end: 24 s."""
    steps = []
    for k in range(1, count + 1):
        steps += [_step("right_sole", [k * tread, -FOOT_Y, k * rise]), _step("left_sole", [k * tread, FOOT_Y, k * rise])]
    return {"name": "exp2_stairs", "robot": "talos",
            "description": f"Paper Exp. 2: TALOS climbs {count} stairs of {rise * 100:.0f} cm x {tread * 100:.0f} cm.",
            "initial_duration": 2.0, "final_duration": 3.0, "swing_duration": 1.4, "support_duration": 0.2,
            "start": TALOS_START, "steps": steps, "terrain": _stairs_terrain(count, rise, tread)}


def exp3_handrail(count: int = 4, rise: float = 0.15, tread: float = 0.30, rail_y: float = -0.42,
                  rail_height: float = 0.85) -> dict[str, Any]:
    """Exp. 3: ``count`` stairs of ``rise`` [m] with the right gripper on a
    handrail. Every move (right foot, left foot, then the gripper slides
    forward on the rail) is a 1.8 s double support (one foot + the gripper,
    or the two feet) followed by a 0.4 s triple support.

    The rail runs parallel to the stairs, ``rail_height`` [m] above the
    treads' line, at ``rail_y`` [m] (to the right, within the arm's reach
    of the torso): a horizontal bar at 1 m would sit 0.4 m above the top
    tread, below the hand's reach. The grasp is a point contact whose normal
    leans inward (0.3 rad roll) with friction 0.7 (a hand closed on a bar).
    """
    slope = rise / tread

    def grasp(x: float) -> dict[str, Any]:
        return _step("right_gripper", [x, rail_y, rail_height + slope * x], rpy=[-0.3, 0.0, 0.0], mu=0.7)

    steps = [grasp(0.15)]
    for k in range(1, count + 1):
        steps += [_step("right_sole", [k * tread, -FOOT_Y, k * rise]), _step("left_sole", [k * tread, FOOT_Y, k * rise]),
                  grasp(k * tread + 0.15)]
    steps.append({"effector": "right_gripper", "break": True})
    length = (count + 1.5) * tread
    pitch = -float(np.arctan(slope))
    rail = {"xyz": _round([length / 2.0 - 0.3, rail_y, rail_height + slope * (length / 2.0 - 0.3) - 0.02]),
            "rpy": [0.0, round(pitch, 6), 0.0], "size": _round([length / np.cos(pitch), 0.04, 0.04])}
    return {"name": "exp3_handrail", "robot": "talos",
            "description": f"Paper Exp. 3: TALOS climbs {count} stairs of {rise * 100:.0f} cm with a handrail.",
            "initial_duration": 2.0, "final_duration": 3.0, "swing_duration": 1.8, "support_duration": 0.4,
            "start": TALOS_START, "steps": steps, "terrain": _stairs_terrain(count, rise, tread) + [rail]}


def quadruped_walk(cycles: int = 3, stride: float = 0.08) -> dict[str, Any]:
    """Solo-12 crawls (one foot at a time: hind-left, front-left, hind-right,
    front-right) on uneven ground: each foothold a flat block whose height
    follows a fixed pattern of 0-4 cm; 0.4 s swings, 0.4 s four-foot supports."""
    feet = {"FL_FOOT": [0.195, 0.169], "FR_FOOT": [0.195, -0.169], "HL_FOOT": [-0.195, 0.169],
            "HR_FOOT": [-0.195, -0.169]}
    heights = [0.02, 0.0, 0.04, 0.01, 0.03, 0.0, 0.02, 0.04, 0.01, 0.03, 0.0, 0.02]
    steps, terrain = [], [{"xyz": [0.0, 0.0, -0.025], "size": [0.7, 0.6, 0.05]}]
    index = 0
    for cycle in range(1, cycles + 1):
        for name in ("HL_FOOT", "FL_FOOT", "HR_FOOT", "FR_FOOT"):
            x, y = feet[name][0] + cycle * stride, feet[name][1]
            z = heights[index % len(heights)]
            steps.append(_step(name, [x, y, z]))
            terrain.append({"xyz": _round([x, y, z / 2.0 - 0.01]), "size": _round([0.06, 0.06, z + 0.02])})
            index += 1
    return {"name": "quadruped_walk", "robot": "solo12",
            "description": "Solo-12 crawls on uneven ground (footholds 0-4 cm high); forces control only.",
            "initial_duration": 0.6, "final_duration": 0.8, "swing_duration": 0.4, "support_duration": 0.4,
            "start": {n: {"xyz": [p[0], p[1], 0.0]} for n, p in feet.items()}, "steps": steps,
            "terrain": terrain}


BUILDERS: dict[str, Callable[[], dict[str, Any]]] = {
    "exp1_long_steps": exp1_long_steps, "exp2_stairs": exp2_stairs, "exp3_handrail": exp3_handrail,
    "quadruped_walk": quadruped_walk}
"""Scenario name -> builder of its YAML dict."""


def write_scenarios(directory: Path = CONFIG_DIR / "scenarios") -> list[Path]:
    """Write every built scenario as ``<directory>/<name>.yaml``."""
    paths = []
    for name, build in BUILDERS.items():
        path = Path(directory) / f"{name}.yaml"
        path.write_text("# Generated by: python -m centroidal_lpg.experiments scenarios\n"
                        + yaml.safe_dump(build(), sort_keys=False, default_flow_style=None, width=110))
        paths.append(path)
    return paths
