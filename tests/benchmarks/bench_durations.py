"""Optimised phase durations (OcpSettings.duration_bounds) on Exp. 1.

For wrench and forces: the fixed-duration OCP, free durations within
(0.7, 1.5) x nominal, and the same with the total kept; cost, iterations,
solve time (median of cold solves after one warm-up, interpreted NLP
functions for all three) and the optimised phase durations.

Run: python tests/benchmarks/bench_durations.py [--repeats 3]
Writes tests/benchmarks/results/durations.json and prints the table.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from centroidal_lpg.ocp import CentroidalOcp, OcpSettings  # noqa: E402
from centroidal_lpg.robot import load_robot  # noqa: E402
from centroidal_lpg.scenario import load_scenario  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results" / "durations.json"
SCENARIO = "exp1_long_steps"
BOUNDS = (0.7, 1.5)
VARIANTS = {"fixed": {}, "free": {"duration_bounds": BOUNDS},
            "keep_total": {"duration_bounds": BOUNDS, "keep_total_duration": True}}


def measure(robot, control: str, variant: str, repeats: int) -> dict:
    """One row: build, warm-up solve, then ``repeats`` timed cold solves."""
    sequence = load_scenario(SCENARIO).sequence
    # the Table I grid (tests/benchmarks/bench_ocp.py): 10 per second, >= 2 per phase
    intervals = max(int(round(10.0 * (sequence.duration + 0.2))), 2 * len(sequence.phases) + 2)
    ocp = CentroidalOcp(robot, OcpSettings(control=control, **VARIANTS[variant]), intervals)
    ocp.solve(sequence)
    solutions = [ocp.solve(sequence) for _ in range(repeats)]
    solution = solutions[-1]
    return {"control": control, "variant": variant, "intervals": intervals, "converged": solution.converged,
            "iterations": solution.iterations, "cost": solution.cost, "cost_terms": solution.cost_terms,
            "solve_s": float(np.median([s.solve_time_s for s in solutions])),
            "solver_s": float(np.median([s.timings["solver_s"] for s in solutions])),
            "max_gap": solution.max_gap, "motion_s": solution.sequence.duration,
            "nominal_durations_s": [p.duration for p in sequence.phases],
            "durations_s": [p.duration for p in solution.sequence.phases]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="timed cold solves per row")
    args = parser.parse_args()
    robot = load_robot("talos")
    rows = [measure(robot, control, variant, args.repeats) for control in ("wrench", "forces") for variant in VARIANTS]
    RESULTS.write_text(json.dumps({"scenario": SCENARIO, "bounds": BOUNDS, "repeats": args.repeats,
                                   "rows": rows}, indent=1))
    print(f"{'control':7} {'variant':10} {'cost':>9} {'it':>3} {'solve_s':>7} {'motion_s':>8}  durations / nominal")
    for row in rows:
        ratios = np.array(row["durations_s"]) / np.array(row["nominal_durations_s"])
        print(f"{row['control']:7} {row['variant']:10} {row['cost']:9.4f} {row['iterations']:3d} "
              f"{row['solve_s']:7.3f} {row['motion_s']:8.3f}  {np.array2string(ratios, precision=2)}")


if __name__ == "__main__":
    main()
