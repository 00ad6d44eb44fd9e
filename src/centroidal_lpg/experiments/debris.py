"""Random debris (paper Sec. VI-F, Exp. 4): 12 tilted stepping stones.

Stone ``i`` is placed relative to stone ``i - 1`` with an offset (x, y, z)
and an absolute roll and pitch, each uniform in the set's range. The feet
alternate (right first), so two choices make the paper's ranges walkable:

* x is a stride, the distance a foot travels (the paper's unit in Exp. 1):
  consecutive stones, under different feet, are ``x / 2`` apart, so every
  foot's stride (the mean of two samples) lies in the range. Read as the
  distance between consecutive stones, the difficult set would ask for
  strides up to 1.8 m, beyond TALOS' reach (config/robots/talos.yaml);
* y is taken about the nominal foot separation (``2 * FOOT_Y``).

The two initial footholds are flat ground; the robot ends at rest on the
last two stones. Each sole is placed at the centre of its stone's top face
with the stone's orientation.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..contacts import rotation_from_rpy
from ..scenario import Scenario, scenario_from_dict

FOOT_Y = 0.085
"""Lateral sole position at rest [m]."""

STONE_SIZE = (0.30, 0.20, 0.05)
"""Stone extents (length, width, thickness) [m]; the top face holds a sole."""

STONE_COUNT = 12

RANGES = {
    "simple": (np.array([0.2, -0.05, -0.05, -0.35, -0.35]), np.array([0.4, 0.05, 0.05, 0.35, 0.35])),
    "difficult": (np.array([0.3, -0.1, -0.1, -0.35, -0.35]), np.array([0.9, 0.1, 0.1, 0.35, 0.35])),
}
"""Per set, lower and upper bounds of (dx [m], dy [m], dz [m], roll [rad], pitch [rad])."""


@dataclass(frozen=True)
class DebrisTiming:
    """Phase durations of a debris crossing [s].

    Attributes:
        swing: Single support while a foot moves to the next stone.
        support: Double support after each touch-down.
        initial: Double support at the start.
        final: Double support at the end (at rest).
    """

    swing: float = 0.8
    support: float = 0.4
    initial: float = 0.6
    final: float = 1.0


def sample_offsets(rng: np.random.Generator, set_name: str, count: int = STONE_COUNT) -> np.ndarray:
    """Stone offsets (dx, dy, dz, roll, pitch), uniform in the set's range, shape (count, 5)."""
    low, high = RANGES[set_name]
    return rng.uniform(low, high, size=(count, 5))


def debris_dict(offsets: np.ndarray, name: str = "debris", timing: DebrisTiming = DebrisTiming(),
                friction: float | None = None) -> dict[str, Any]:
    """Scenario dict (compact footstep form, with terrain) from stone offsets.

    Args:
        offsets: (dx, dy, dz, roll, pitch) per stone [m, rad], shape (K, 5).
        name: Scenario name.
        timing: Phase durations.
        friction: Friction coefficient of the stones (default: the robot's).
    """
    feet = ("right_sole", "left_sole")
    previous = np.array([0.0, FOOT_Y, 0.0])  # the left sole: the right foot steps first
    steps, terrain = [], []
    for index, (dx, dy, dz, roll, pitch) in enumerate(np.asarray(offsets, dtype=float)):
        side = -1.0 if index % 2 == 0 else 1.0  # right stones to the right of the left ones
        sole_world = previous + np.array([dx / 2.0, side * 2.0 * FOOT_Y + dy, dz])
        rotation_stone_to_world = rotation_from_rpy(roll, pitch, 0.0)
        centre_world = sole_world - rotation_stone_to_world @ np.array([0.0, 0.0, STONE_SIZE[2] / 2.0])
        step: dict[str, Any] = {"effector": feet[index % 2], "xyz": sole_world.round(6).tolist(),
                                "rpy": [round(float(roll), 6), round(float(pitch), 6), 0.0]}
        if friction is not None:
            step["mu"] = float(friction)
        steps.append(step)
        terrain.append({"xyz": centre_world.round(6).tolist(),
                        "rpy": [round(float(roll), 6), round(float(pitch), 6), 0.0], "size": list(STONE_SIZE)})
        previous = sole_world
    terrain.append({"xyz": [0.0, 0.0, -0.025], "size": [0.5, 0.5, 0.05]})
    return {"name": name, "robot": "talos",
            "description": f"TALOS crosses {len(steps)} tilted stepping stones (random debris, paper Exp. 4).",
            "initial_duration": timing.initial, "final_duration": timing.final,
            "swing_duration": timing.swing, "support_duration": timing.support,
            "start": {"left_sole": {"xyz": [0.0, FOOT_Y, 0.0]}, "right_sole": {"xyz": [0.0, -FOOT_Y, 0.0]}},
            "steps": steps, "terrain": terrain}


def debris_scenario(set_name: str, seed: int, timing: DebrisTiming = DebrisTiming(),
                    friction: float | None = None, stones: int = STONE_COUNT, plan_id: int = 0) -> Scenario:
    """The validated debris scenario number ``seed`` of a set.

    The offsets come from ``numpy.random.default_rng([seed, set index])``, so
    a scenario depends only on its set and seed (and the first stones of a
    shorter crossing are those of the full one).
    """
    data = debris_crossing_dict(set_name, seed, timing, friction, stones)
    return scenario_from_dict(data, data["name"], plan_id)


def debris_crossing_dict(set_name: str, seed: int, timing: DebrisTiming = DebrisTiming(),
                         friction: float | None = None, stones: int = STONE_COUNT) -> dict[str, Any]:
    """The scenario dict of ``debris_scenario`` (named ``debris_<set>_<seed>``)."""
    rng = np.random.default_rng([seed, list(RANGES).index(set_name)])
    offsets = sample_offsets(rng, set_name)[:stones]
    return debris_dict(offsets, f"debris_{set_name}_{seed}", timing, friction)
