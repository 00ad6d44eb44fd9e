"""Contact sequences that exercise the IK without scenario files: a slow
flat walk and stairs for TALOS, a crawl for Solo-12 (``MOTIONS``: phases long
enough for :func:`wb_ik.reference.quasi_static_reference`, 1 s of double
support), and stairs timed like the paper's for the LPG (``LPG_MOTIONS``)."""

from __future__ import annotations

import numpy as np

from centroidal_lpg.contacts import ContactPatch, ContactSequence, Step, expand_steps, validate_sequence
from centroidal_lpg.robot import load_robot

TALOS_FEET = {"left_sole": [0.0, 0.085, 0.0], "right_sole": [0.0, -0.085, 0.0]}
"""TALOS sole positions at rest [m]."""


def walk_sequence(robot_name: str, start: dict[str, list[float]], steps: list[tuple[str, list[float]]],
                  swing_duration: float, support_duration: float) -> ContactSequence:
    """Validated sequence from footholds (flat patches).

    Args:
        robot_name: Robot config name.
        start: Initial contacts, effector -> position [m].
        steps: (effector, new position [m]) in order.
        swing_duration: Length of each swing phase [s].
        support_duration: Length of each support phase, and of the first and last [s].
    """
    robot = load_robot(robot_name)
    sequence = expand_steps(robot_name, [ContactPatch(n, np.array(p, dtype=float)) for n, p in start.items()],
                            [Step(n, ContactPatch(n, np.array(p, dtype=float)), swing_duration, support_duration)
                             for n, p in steps],
                            initial_duration=support_duration, final_duration=support_duration)
    return validate_sequence(sequence, tuple(robot.config.effectors), robot.config.reach,
                             robot.config.default_friction)


def talos_flat_walk() -> ContactSequence:
    """The footholds of ``config/scenarios/flat_walk.yaml``, 1 s double support."""
    steps = [("right_sole", [0.15, -0.085, 0.0]), ("left_sole", [0.30, 0.085, 0.0]),
             ("right_sole", [0.45, -0.085, 0.0]), ("left_sole", [0.60, 0.085, 0.0]),
             ("right_sole", [0.60, -0.085, 0.0])]
    return walk_sequence("talos", TALOS_FEET, steps, 0.8, 1.0)


def talos_stairs(rise: float, count: int = 2, tread: float = 0.3, swing_duration: float = 0.8,
                 support_duration: float = 1.0) -> ContactSequence:
    """Up ``count`` stairs of ``rise`` [m] and ``tread`` [m], both feet on each."""
    steps = []
    for k in range(1, count + 1):
        steps += [("right_sole", [k * tread, -0.085, k * rise]), ("left_sole", [k * tread, 0.085, k * rise])]
    return walk_sequence("talos", TALOS_FEET, steps, swing_duration, support_duration)


def talos_long_stride(stride: float = 0.7, steps: int = 4, swing_duration: float = 1.0,
                      support_duration: float = 0.3) -> ContactSequence:
    """Long steps (paper Exp. 1): each foot moves ``stride`` [m] (the feet are
    ``stride / 2`` apart in double support); the last step closes the feet."""
    names = ("right_sole", "left_sole")
    position = {name: 0.0 for name in names}
    footholds = []
    for k in range(steps):
        name = names[k % 2]
        position[name] = (k + 1) * stride / 2 if k < steps - 1 else position[names[(k + 1) % 2]]
        footholds.append((name, [position[name], TALOS_FEET[name][1], 0.0]))
    return walk_sequence("talos", TALOS_FEET, footholds, swing_duration, support_duration)


def solo_crawl(stride: float = 0.06, cycles: int = 2) -> ContactSequence:
    """One foot at a time (hind-left, front-left, hind-right, front-right), ``stride`` [m] each."""
    robot = load_robot("solo12")
    feet = {n: robot.transform_effector_to_world(robot.q_reference, n)[:3, 3] * [1.0, 1.0, 0.0]
            for n in robot.config.effectors}
    start = {n: p.tolist() for n, p in feet.items()}
    steps = []
    for _ in range(cycles):
        for name in ("HL_FOOT", "FL_FOOT", "HR_FOOT", "FR_FOOT"):
            feet[name] = feet[name] + [stride, 0.0, 0.0]
            steps.append((name, feet[name].tolist()))
    return walk_sequence("solo12", start, steps, 0.3, 0.6)


MOTIONS = {
    "talos": {"walk_quasi_static": talos_flat_walk, "stairs_10cm_quasi_static": lambda: talos_stairs(0.10),
              "stairs_15cm_quasi_static": lambda: talos_stairs(0.15)},
    "solo12": {"crawl_quasi_static": solo_crawl},
}
"""Per robot, named sequence builders."""

LPG_MOTIONS = {
    "talos": {"stairs_10cm": lambda: talos_stairs(0.10, swing_duration=1.4, support_duration=0.2),
              "long_stride_0.7m": talos_long_stride},
}
"""Per robot, sequences timed for the LPG, for scenarios that
``config/scenarios`` does not have yet: the paper's Exp. 2 (10 cm steps of
30 cm, 1.4 s single and 0.2 s double supports; two steps here) and long
steps as in Exp. 1 (a 0.7 m stride: the OCP did not converge on the paper's
0.9 m with these timings)."""
