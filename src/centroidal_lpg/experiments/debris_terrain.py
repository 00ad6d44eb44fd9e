"""The Table II debris fields as a contact planner's input: the stones only (issue 22).

The planner gets the stones' top faces and a goal, never the generator's
footholds; those stay the baseline the benchmark compares with
(``tests/benchmarks/bench_planner.py``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from contact_planner import Terrain, box_top, make_terrain

from ..contacts import rotation_from_rpy
from .debris import debris_crossing_dict


def debris_terrain(set_name: str, seed: int, stones: int = 12,
                   friction: float | None = 0.7) -> tuple[Terrain, np.ndarray, dict[str, Any]]:
    """The stones of a Table II crossing as surfaces, the goal and the generator's own dict.

    Args:
        set_name: ``simple`` or ``difficult``.
        seed: The field's seed (``debris_crossing_dict``'s).
        stones: Stones of the field.
        friction: Friction coefficient of every surface [-] (Table II's 0.7; None: the robot's).

    Returns:
        (terrain: the stones' top faces, then the start ground; goal (x, y) [m]:
        the centre of the last two stones' top faces; the generator's
        scenario dict, whose footholds are the baseline).
    """
    data = debris_crossing_dict(set_name, seed, stones=stones, friction=friction)
    surfaces = []
    for index, box in enumerate(data["terrain"]):
        rotation = rotation_from_rpy(*box.get("rpy", [0.0, 0.0, 0.0]))
        name = "ground" if index == len(data["terrain"]) - 1 else f"stone {index}"
        surfaces.append(box_top(box["xyz"], rotation, box["size"], friction or 0.0, name=name))
    goal = np.mean([surface.centroid_world for surface in surfaces[-3:-1]], axis=0)[:2]
    return make_terrain(surfaces), goal, data
