"""Point-force (``forces``) against wrench receding horizon at 100 Hz.

Steps two ``RecedingHorizon`` planners (H = 2 s, compiled NLP functions,
open loop) over every tick of each scenario, interleaved tick by tick (the
order alternating) so that the machine's load falls on both alike: ticks that
converged, solve times (``MpcResult.solve_time_s``, the cold retry included)
and iterations per formulation, and the ratio of the forces' solve p99 to the
wrench's. Issue 19's targets: >= 99 % converged ticks and a p99 ratio <= 3.

Run: python tests/benchmarks/bench_forces_mpc.py [--quick] [--scenarios ...]
     [--set key=value ...]   (OcpSettings overrides of the forces planner)
Writes tests/benchmarks/results/forces_mpc.json (or forces_mpc_quick.json)
and prints the table.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import shlex
import sys
from dataclasses import asdict, replace
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import yaml  # noqa: E402

from centroidal_lpg.mpc import RecedingHorizon  # noqa: E402
from centroidal_lpg.ocp import OcpSettings  # noqa: E402
from centroidal_lpg.robot import load_robot  # noqa: E402
from centroidal_lpg.scenario import load_scenario  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
SCENARIOS = ("flat_walk", "exp1_long_steps", "exp2_stairs")
HORIZON_S = 2.0
TICK_S = 0.01
QUICK_END_S = 2.0
"""--quick: the flat walk's first 2 s (its first step and touch-down at 1.4 s)."""


def overrides(pairs: list[str]) -> dict:
    """``key=value`` pairs, each value parsed as YAML (1.0e-3, null, true)."""
    parsed = {}
    for pair in pairs:
        key, _, value = pair.partition("=")
        parsed[key] = yaml.safe_load(value)
    return parsed


def summary(results: list) -> dict:
    """Convergence, solve-time [ms] and iteration statistics of one planner's ticks."""
    times = 1e3 * np.array([r.solve_time_s for r in results])
    iterations = np.array([r.iterations for r in results])
    failed = [round(r.time_s, 2) for r in results if not r.ok]
    return {"ticks": len(results), "failed": len(failed), "failed_times_s": failed,
            "converged_percent": 100.0 * (1 - len(failed) / len(results)),
            "solve_p50_ms": float(np.median(times)), "solve_p99_ms": float(np.percentile(times, 99)),
            "solve_max_ms": float(times.max()), "iterations_p50": float(np.median(iterations)),
            "iterations_p99": float(np.percentile(iterations, 99)), "iterations_max": int(iterations.max())}


def run(name: str, settings: dict[str, OcpSettings], end_s: float | None) -> dict:
    """Both planners over the scenario's ticks (to ``end_s`` [s] if given)."""
    sequence = load_scenario(name).sequence
    robot = load_robot(sequence.robot)
    planners = {control: RecedingHorizon(robot, s, HORIZON_S) for control, s in settings.items()}
    for planner in planners.values():
        planner.set_sequence(sequence)
    results = {control: [] for control in planners}
    ticks = np.arange(0.0, sequence.duration if end_s is None else min(end_s, sequence.duration), TICK_S)
    for index, time_s in enumerate(ticks):
        order = list(planners) if index % 2 == 0 else list(planners)[::-1]
        for control in order:
            results[control].append(planners[control].step(round(float(time_s), 2)))
    rows = {control: summary(r) for control, r in results.items()}
    rows["p99_ratio"] = rows["forces"]["solve_p99_ms"] / rows["wrench"]["solve_p99_ms"]
    rows["p50_ratio"] = rows["forces"]["solve_p50_ms"] / rows["wrench"]["solve_p50_ms"]
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help=f"the flat walk's first {QUICK_END_S} s only")
    parser.add_argument("--scenarios", nargs="+", default=list(SCENARIOS))
    parser.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE",
                        help="OcpSettings overrides of the forces planner (e.g. barrier_init_warm=1.0e-5)")
    args = parser.parse_args()
    base = replace(OcpSettings.from_yaml(), compiled=True)
    settings = {"wrench": replace(base, control="wrench"),
                "forces": replace(base, control="forces", **overrides(args.set))}
    scenarios = ["flat_walk"] if args.quick else args.scenarios
    load_start = os.getloadavg()
    started = datetime.datetime.now(datetime.timezone.utc)
    table = {name: run(name, settings, QUICK_END_S if args.quick else None) for name in scenarios}
    record = {"date": started.isoformat(timespec="seconds"),
              "command": " ".join(shlex.quote(a) for a in [Path(sys.argv[0]).name, *sys.argv[1:]]),
              "machine": {"cpus": os.cpu_count(), "platform": platform.platform(),
                          "load_average_start": load_start, "load_average_end": os.getloadavg()},
              "horizon_s": HORIZON_S, "tick_s": TICK_S, "quick": args.quick,
              "settings": {control: asdict(s) for control, s in settings.items()}, "scenarios": table}
    path = RESULTS / ("forces_mpc_quick.json" if args.quick else "forces_mpc.json")
    path.write_text(json.dumps(record, indent=1))
    print(f"load average {load_start[0]:.1f} -> {os.getloadavg()[0]:.1f}; {path}")
    print(f"{'scenario':16} {'control':7} {'ticks':>5} {'conv %':>6} {'p50 ms':>7} {'p99 ms':>7} {'max ms':>7} "
          f"{'it p50':>6} {'it p99':>6} {'it max':>6}")
    for name, rows in table.items():
        for control in ("wrench", "forces"):
            row = rows[control]
            print(f"{name:16} {control:7} {row['ticks']:5d} {row['converged_percent']:6.1f} "
                  f"{row['solve_p50_ms']:7.1f} {row['solve_p99_ms']:7.1f} {row['solve_max_ms']:7.0f} "
                  f"{row['iterations_p50']:6.0f} {row['iterations_p99']:6.0f} {row['iterations_max']:6d}")
        print(f"{name:16} forces / wrench: p50 x{rows['p50_ratio']:.1f}, p99 x{rows['p99_ratio']:.1f}; "
              f"forces failed at {rows['forces']['failed_times_s'][:10]}")


if __name__ == "__main__":
    main()
