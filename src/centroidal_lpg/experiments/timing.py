"""Table I (time scores) and the solutions behind Fig. 9 and Fig. 11."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..contacts import ContactPatch, ContactSequence, Step, expand_steps
from ..scenario import load_scenario
from .debris_run import intervals_for

PAPER_TABLE1 = {("exp1_long_steps", "wrench"): {"motion_s": 8.0, "total_s": 1.23, "iterations": 22, "per_iteration_s": 0.056},
                ("exp1_long_steps", "forces"): {"motion_s": 8.0, "total_s": 3.89, "iterations": 40, "per_iteration_s": 0.097},
                ("exp2_stairs", "wrench"): {"motion_s": 24.0, "total_s": 8.0, "iterations": 42, "per_iteration_s": 0.19},
                ("exp3_handrail", "wrench"): {"motion_s": 36.0, "total_s": 10.0, "iterations": 15, "per_iteration_s": 0.66}}
"""Paper Table I: motion duration [s], computation time [s], iterations, time per iteration [s]."""


@dataclass
class TimedSolve:
    """One Table I cell.

    Attributes:
        experiment: Scenario name.
        control: ``wrench`` or ``forces``.
        solution: The (last) OCP solution.
        row: The table row (JSON-ready).
    """

    experiment: str
    control: str
    solution: Any
    row: dict[str, Any]


def solve_scenario(robot, name: str, control: str, repeats: int = 1, **settings: Any) -> TimedSolve:
    """Solve a scenario from rest; median solve time over ``repeats`` cold solves.

    Args:
        robot: The robot model.
        name: Scenario name.
        control: ``wrench`` or ``forces``.
        repeats: Cold solves timed (each from the same initial guess).
        settings: OcpSettings overrides (e.g. weight_proxy=0).
    """
    from ..ocp import CentroidalOcp, OcpSettings

    sequence = load_scenario(name).sequence
    intervals = intervals_for(sequence.duration, len(sequence.phases), 10.0)
    # only the effectors the scenario uses: the point-force problem has no variables for idle hands
    ocp = CentroidalOcp(robot, OcpSettings(control=control, **settings), intervals, effectors=sequence.effectors)
    times, solution = [], None
    for _ in range(max(repeats, 1)):
        solution = ocp.solve(sequence)
        times.append(solution.solve_time_s)
    total = float(np.median(times))
    row = {"experiment": name, "control": control, "motion_s": float(sequence.duration),
           "phases": len(sequence.phases), "intervals": intervals, "build_s": ocp.build_time_s,
           "converged": solution.converged, "status": solution.status, "iterations": solution.iterations,
           "total_s": total, "per_iteration_s": total / max(solution.iterations, 1),
           "per_iteration_per_motion_s": total / max(solution.iterations, 1) / sequence.duration,
           "max_gap": solution.max_gap, "repeats": len(times)}
    paper = PAPER_TABLE1.get((name, control))
    if paper:
        row["paper"] = paper
        row["paper_per_iteration_per_motion_s"] = paper["per_iteration_s"] / paper["motion_s"]
    return TimedSolve(name, control, solution, row)


RELAXED_TOLERANCE = 1e-3
"""Tolerance of the second solve of a cell that did not converge at the
default tolerance: fatrop reaches a feasible point with a stalled objective,
and only the dual infeasibility keeps decreasing slowly (docs/experiments.md)."""


def table1(robot, repeats: int = 1, progress: bool = True, compiled: bool = True) -> list[TimedSolve]:
    """Every Table I cell: Exp. 1 (wrench, forces), Exp. 2 and Exp. 3 (wrench),
    with the default settings and compiled NLP functions (``OcpSettings.compiled``;
    the first run on a machine spends a few minutes in gcc); a cell that does
    not converge is solved again at ``RELAXED_TOLERANCE`` (an extra row with
    ``tolerance`` set)."""
    from tqdm import tqdm

    from ..ocp import OcpSettings

    cells = []
    for name, control in tqdm(list(PAPER_TABLE1), desc="Table I", disable=not progress):
        cell = solve_scenario(robot, name, control, repeats, compiled=compiled)
        cell.row["tolerance"] = OcpSettings().tolerance
        cell.row["compiled"] = compiled
        cells.append(cell)
        if not cell.solution.converged:
            relaxed = solve_scenario(robot, name, control, repeats, tolerance=RELAXED_TOLERANCE, compiled=compiled)
            relaxed.row["tolerance"] = RELAXED_TOLERANCE
            cells.append(relaxed)
    return cells


def flat_walk_sequence(steps: int, stride: float = 0.25) -> ContactSequence:
    """A flat walk of ``steps`` steps (2 * steps + 1 phases), rest to rest, for Fig. 10."""
    feet = {"left_sole": 0.085, "right_sole": -0.085}
    start = [ContactPatch(name, np.array([0.0, y, 0.0]), friction_coefficient=0.3) for name, y in feet.items()]
    moves = []
    for i in range(steps):
        name = "right_sole" if i % 2 == 0 else "left_sole"
        x = stride * (i + 1) / 2 if i < steps - 1 else stride * i / 2
        moves.append(Step(name, ContactPatch(name, np.array([x, feet[name], 0.0]), friction_coefficient=0.3), 0.8, 0.2))
    return expand_steps("talos", start, moves, 0.5, 0.5)


def scaling(robot, phase_counts: list[int], progress: bool = True) -> list[dict[str, Any]]:
    """Fig. 10: time per iteration against the number of phases (flat walks, CWC)."""
    from tqdm import tqdm

    from ..ocp import CentroidalOcp, OcpSettings

    rows = []
    for phases in tqdm(phase_counts, desc="Fig. 10", disable=not progress):
        sequence = flat_walk_sequence(max((phases - 1) // 2, 1))
        intervals = intervals_for(sequence.duration, len(sequence.phases), 10.0)
        for control in ("wrench", "forces"):
            ocp = CentroidalOcp(robot, OcpSettings(control=control), intervals, effectors=sequence.effectors)
            start = time.perf_counter()
            solution = ocp.solve(sequence)
            wall = time.perf_counter() - start
            rows.append({"phases": len(sequence.phases), "control": control, "intervals": intervals,
                         "motion_s": sequence.duration, "converged": solution.converged,
                         "iterations": solution.iterations, "total_s": wall,
                         "per_iteration_s": wall / max(solution.iterations, 1)})
    return rows
