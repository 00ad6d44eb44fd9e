"""Benchmark of the closed loop in MuJoCo (issue 9): push recovery and speed.

    python tests/benchmarks/bench_closed_loop.py [--quick]

TALOS walks the first two steps of flat_walk at the scenario's timing
(0.8 s swings, 0.25 s double supports) on the centroidal OCP's plan (wrench control). A push
of 0.1 s hits the base during the first single support (0.3 s after
lift-off), in four directions. For each direction and each loop, bisection on the impulse finds
the largest one survived (no fall, final CoM within 5 cm of the plan's,
every touch-down within 5 cm of its placement):

- closed loop: task-space controller on the measured CoM / angular
  momentum, tracking the original plan;
- closed loop with re-planning (lateral outward only; skipped by --quick):
  the same, with the centroidal OCP re-solved over 2 s from the measured
  state every 0.1 s of simulated time (the physics waits for each solve);
- open loop: joint-space replay of the unpushed closed-loop run (its whole
  motion and forces) with no centroidal feedback.

Then the whole flat_walk (5 steps, OCP plan) in closed loop: tracking
errors and the real-time factor, wall and CPU. Writes tests/benchmarks/results/closed_loop.json
and closed_loop.png (CoM of the largest lateral push survived in closed loop
against the same push in open loop).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # small matrices: BLAS threads only add latency

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

from centroidal_lpg.ocp import OcpSettings  # noqa: E402
from centroidal_lpg.robot import load_robot  # noqa: E402
from centroidal_lpg.scenario import load_scenario  # noqa: E402
from wb_ik.sim import Push  # noqa: E402
from wb_ik.sim.closed_loop import Experiment, retimed_scenario, survived  # noqa: E402
from wb_ik.sim.replan import ReplannerFactory, offline_plan  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
DIRECTIONS = {"sagittal_forward": (1.0, 0.0), "sagittal_backward": (-1.0, 0.0),
              "lateral_outward": (0.0, 1.0), "lateral_inward": (0.0, -1.0)}
"""Push directions in the world frame; the first single support stands on
the left foot, so +y pushes outward (away from the swing foot)."""
PUSH_DURATION = 0.1
PUSH_DELAY = 0.3


def largest_survived(runner, direction: np.ndarray, push_start: float,
                     upper_impulse: float, iterations: int, bar) -> tuple[float, dict]:
    """Bisection on the impulse [N s] in [0, upper_impulse] of pushes run by
    ``runner(pushes)``; returns the largest survived and the run records."""
    lower, upper = 0.0, upper_impulse
    records = {}
    _, result = runner((Push(direction * upper / PUSH_DURATION, push_start, PUSH_DURATION),))
    bar.update(1)
    records[upper] = result
    if survived(result):
        return upper, records
    for _ in range(iterations):
        middle = 0.5 * (lower + upper)
        _, result = runner((Push(direction * middle / PUSH_DURATION, push_start, PUSH_DURATION),))
        bar.update(1)
        records[middle] = result
        if survived(result):
            lower = middle
        else:
            upper = middle
    return lower, records


def plot(experiment: Experiment, impulse: float, push_start: float, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    push = (Push(np.array([0.0, impulse / PUSH_DURATION, 0.0]), push_start, PUSH_DURATION),)
    closed, _ = experiment.closed_loop(push)
    open_, _ = experiment.open_loop(push)
    figure, axis = plt.subplots(figsize=(8, 4))
    plan = np.array(closed.com_original)
    axis.plot(closed.times, plan[:, 1], "k--", label="plan")
    axis.plot(closed.times, np.array(closed.com)[:, 1], label="closed loop")
    axis.plot(open_.times, np.array(open_.com)[:, 1], label="open loop" + (" (fell)" if open_.fell else ""))
    axis.axvspan(push_start, push_start + PUSH_DURATION, color="red", alpha=0.2, label=f"push {impulse:.0f} N s")
    axis.set_xlabel("time [s]")
    axis.set_ylabel("CoM y [m]")
    axis.set_ylim(-0.3, 0.4)
    axis.set_title("TALOS in MuJoCo, lateral push in single support")
    axis.legend(loc="upper left")
    figure.tight_layout()
    figure.savefig(path, dpi=120)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="2 directions, 3 bisection steps")
    args = parser.parse_args()
    iterations = 3 if args.quick else 5
    directions = dict(list(DIRECTIONS.items())[::2]) if args.quick else DIRECTIONS
    upper_impulse = 80.0

    robot = load_robot("talos")
    # The scenario's own timing (0.25 s double supports), first two steps.
    sequence = retimed_scenario("flat_walk", 0.25, steps=2)
    print("solving the centroidal OCP of the push runs and of the whole walk ...", flush=True)
    # The wrench control, as the pipeline: the point-force optimum keeps the
    # single-support CoP within 5 mm of the sole's edge, and a replay of a run
    # that follows it that closely drifts off unpushed (no open-loop baseline).
    ocp_settings = OcpSettings.from_yaml(control="wrench")
    experiment = Experiment(robot, sequence, offline_plan(robot, sequence, ocp_settings))
    push_start = float(sequence.start_times[1]) + PUSH_DELAY
    rows = []
    with tqdm(total=len(directions) * 2 * (iterations + 1) + 1, desc="push runs", unit="run") as bar:
        _ = experiment.nominal
        bar.update(1)
        for name, (x, y) in directions.items():
            direction = np.array([x, y, 0.0])
            closed, _ = largest_survived(experiment.closed_loop, direction, push_start, upper_impulse, iterations, bar)
            open_, _ = largest_survived(experiment.open_loop, direction, push_start, upper_impulse, iterations, bar)
            rows.append({"direction": name, "direction_world": [x, y, 0.0],
                         "closed_loop_max_impulse_Ns": round(closed, 2), "open_loop_max_impulse_Ns": round(open_, 2),
                         "resolution_Ns": round(upper_impulse / 2**iterations, 2)})

    replan_rows = []
    if not args.quick:
        factory = ReplannerFactory(robot, sequence, settings=ocp_settings)
        replanning = Experiment(robot, sequence, experiment.trajectory, experiment.simulator,
                                replanner_factory=factory)
        replan_iterations = 3
        with tqdm(total=replan_iterations + 1, desc="re-planning push runs", unit="run") as bar:
            best, _ = largest_survived(replanning.closed_loop, np.array([0.0, 1.0, 0.0]), push_start, 60.0,
                                       replan_iterations, bar)
        replan_rows.append({"direction": "lateral_outward", "closed_loop_replan_max_impulse_Ns": round(best, 2),
                            "resolution_Ns": round(60.0 / 2**replan_iterations, 2),
                            "median_solve_ms": round(1e3 * float(np.median(factory.solve_times)), 1),
                            "solve_failures": factory.failures})

    full = load_scenario("flat_walk").sequence
    walk = Experiment(robot, full, offline_plan(robot, full, ocp_settings), experiment.simulator)
    log, result = walk.closed_loop()
    controller_ms = 1e3 * log.controller_time_s / len(log.times)

    print(f"\nPush recovery, TALOS, first single support of flat_walk (OCP plan), "
          f"push {PUSH_DURATION} s at lift-off + {PUSH_DELAY} s")
    print(f"{'direction':<20}{'closed loop [N s]':>20}{'open loop [N s]':>18}")
    for row in rows:
        print(f"{row['direction']:<20}{row['closed_loop_max_impulse_Ns']:>20.1f}"
              f"{row['open_loop_max_impulse_Ns']:>18.1f}")
    for row in replan_rows:
        print(f"{row['direction'] + ' + re-planning':<20}{row['closed_loop_replan_max_impulse_Ns']:>20.1f}"
              f"{'':>18}  (OCP solve median {row['median_solve_ms']:.0f} ms)")
    print(f"\nflat_walk (5 steps, {full.duration:.1f} s, OCP plan) closed loop at {result.physics_rate:.0f} Hz: "
          f"completed={result.completed}, max CoM error {100 * result.max_com_error:.1f} cm, "
          f"max foot slip {1000 * result.max_foot_slip:.1f} mm")
    print(f"real-time factor {result.realtime_factor:.2f} (wall), {result.realtime_factor_cpu:.2f} (CPU); "
          f"controller {controller_ms:.2f} ms per physics step")

    RESULTS.mkdir(parents=True, exist_ok=True)
    lateral = next(r for r in rows if r["direction"] == "lateral_outward")
    plot(experiment, lateral["closed_loop_max_impulse_Ns"], push_start, RESULTS / "closed_loop.png")
    payload = {
        "push": rows,
        "push_replan": replan_rows,
        "realtime_factor": round(result.realtime_factor, 3),
        "realtime_factor_cpu": round(result.realtime_factor_cpu, 3),
        "controller_ms_per_step": round(controller_ms, 3),
        "physics_rate_hz": result.physics_rate,
        "walk": {"scenario": "flat_walk", "plan": "centroidal OCP (wrench control), whole sequence",
                 "duration_s": round(full.duration, 3),
                 "completed": result.completed, "max_com_error_m": round(result.max_com_error, 4),
                 "max_foot_slip_m": round(result.max_foot_slip, 4),
                 "max_placement_error_m": round(result.max_placement_error, 4)},
        "push_setup": {"scenario": "flat_walk, first 2 steps, its own timing", "duration_s": PUSH_DURATION,
                       "start_after_lift_off_s": PUSH_DELAY, "applied_at": "base link CoM",
                       "plan": "centroidal OCP (centroidal_lpg.ocp, wrench control), whole sequence, offline",
                       "closed_loop": "task-space QP on the measured CoM / angular momentum, no re-planning",
                       "open_loop": "joint-space replay of the unpushed closed-loop run, no centroidal feedback",
                       "replanning": "OCP over 2 s from the measured (c, dc, L/m) every 0.1 s, warm-started",
                       "survived": "no fall, touch-downs within 5 cm, 0.5 s after the end the CoM over the "
                                   "final support at < 5 cm/s"},
        "quick": args.quick,
        "machine": {"python": platform.python_version(), "processor": platform.processor() or platform.machine(),
                    "cpus": os.cpu_count()},
    }
    (RESULTS / "closed_loop.json").write_text(json.dumps(payload, indent=2) + "\n")
    print(f"wrote {RESULTS / 'closed_loop.json'} and closed_loop.png")


if __name__ == "__main__":
    main()
