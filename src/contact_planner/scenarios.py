"""Terrains of the paper's scenarios as surfaces only: stairs, a gap, the
debris stones of Table II (the stones, not the generator's footholds)."""

from __future__ import annotations

from typing import Any

import numpy as np

from centroidal_lpg.contacts import ContactPatch, rotation_from_rpy
from centroidal_lpg.experiments.debris import FOOT_Y, debris_crossing_dict

from .terrain import Surface, Terrain, box_top, make_terrain


def standing_start(robot: str = "talos", x: float = 0.0, z: float = 0.0) -> tuple[ContactPatch, ...]:
    """The hand-written scenarios' start stance at (x, 0, z) [m]."""
    if robot == "talos":
        return (ContactPatch("left_sole", np.array([x, FOOT_Y, z])), ContactPatch("right_sole", np.array([x, -FOOT_Y, z])))
    if robot == "solo12":
        return tuple(ContactPatch(name, np.array([x + dx, dy, z])) for name, dx, dy in
                     (("FL_FOOT", 0.1946, 0.1469), ("FR_FOOT", 0.1946, -0.1469),
                      ("HL_FOOT", -0.1946, 0.1469), ("HR_FOOT", -0.1946, -0.1469)))
    raise ValueError(f"no start stance for robot '{robot}'")


def stairs_terrain(steps: int = 6, rise: float = 0.10, tread: float = 0.30, width: float = 0.8,
                   landing: float = 0.7, friction: float = 0.0) -> Terrain:
    """Exp. 2's stairs as surfaces: the ground up to x = 0.15 m, then ``steps`` stairs of
    ``rise`` x ``tread`` [m] (the paper's: 6 x 10 cm x 30 cm), the last one a landing ``landing`` [m] long."""
    first = 0.5 * tread
    surfaces: list[Surface] = [box_top([first - 0.25, 0.0, -0.025], np.eye(3), [0.5, width, 0.05], friction,
                                       name="ground")]
    for k in range(1, steps + 1):
        length = tread if k < steps else landing
        x = first + (k - 1) * tread + 0.5 * length
        surfaces.append(box_top([x, 0.0, k * rise - 0.025], np.eye(3), [length, width, 0.05], friction,
                                name=f"stair {k}"))
    return make_terrain(surfaces)


def stairs_goal(steps: int = 6, tread: float = 0.30) -> np.ndarray:
    """(x, y) [m] of Exp. 2's final stance on :func:`stairs_terrain`: the middle of the last stair's first tread."""
    return np.array([steps * tread, 0.0])  # the ground ends half a tread before x = 0


def debris_terrain(set_name: str, seed: int, stones: int = 12, friction: float | None = 0.7) -> tuple[Terrain, np.ndarray, dict[str, Any]]:
    """The stones of a Table II crossing as surfaces, the goal and the generator's own dict.

    Returns:
        (terrain: the start ground and the stones' top faces; goal (x, y) [m]:
        the centre of the last two stones' top faces; the generator's
        scenario dict, whose footholds are the baseline).
    """
    data = debris_crossing_dict(set_name, seed, stones=stones, friction=friction)
    surfaces = []
    tops = []
    for index, box in enumerate(data["terrain"]):
        rotation = rotation_from_rpy(*box.get("rpy", [0.0, 0.0, 0.0]))
        top = box_top(box["xyz"], rotation, box["size"], friction or 0.0,
                      name="ground" if index == len(data["terrain"]) - 1 else f"stone {index}")
        surfaces.append(top)
        tops.append(top.centroid_world)
    goal = np.mean(tops[-3:-1], axis=0)[:2]
    return make_terrain(surfaces), goal, data
