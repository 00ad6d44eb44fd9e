"""Terrains of the paper's scenarios as surfaces only (Exp. 2's stairs) and
the start stance of the hand-written scenarios; the Table II debris stones are
in ``centroidal_lpg.experiments.debris_terrain``."""

from __future__ import annotations

import numpy as np

from centroidal_lpg.contacts import ContactPatch

from .terrain import Surface, Terrain, box_top, make_terrain

FOOT_Y = 0.085
"""Lateral sole position at rest [m] (config/scenarios/*.yaml)."""


def standing_start(robot: str = "talos", x: float = 0.0, z: float = 0.0) -> tuple[ContactPatch, ...]:
    """The hand-written scenarios' start stance at (x, 0, z) [m] (TALOS: the planner's biped)."""
    if robot != "talos":
        raise ValueError(f"no start stance for robot '{robot}'")
    return (ContactPatch("left_sole", np.array([x, FOOT_Y, z])),
            ContactPatch("right_sole", np.array([x, -FOOT_Y, z])))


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
