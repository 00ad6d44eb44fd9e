"""What a robot would have to follow in the centroidal plans: friction use,
angular momentum, the final rest (docs/ocp.md, "Plans a robot can follow").

Run: python tests/benchmarks/bench_plan_quality.py [--scenarios flat_walk ...]
    [--rate 20] [--horizon 2.0] [--control wrench|forces] [--set key=value ...]

For each scenario, the receding horizon (compiled, open loop) ticks at
``--rate`` over the whole sequence as the lpg node does, and every tick's
trajectory is what the node publishes. Measured on them, with code of its own
(the plan's normals and mu, not the OCP's cones):

* friction: max over every knot of every tick and every contact point of
  |f_t| / (mu f_n), mu the plan's (points under 1e-3 of the weight skipped);
* angular momentum: max and median |L| [kg m^2/s] over the knot-0 states
  (the plan that is executed) and the max over every knot;
* final rest: per foot its share of the total normal force at the last knot
  of the last tick, and the horizontal distance from the CoM to the mean of
  the final phase's foot positions [m];
* solver: ticks that converged, fallbacks, median and p99 solve time [ms],
  iterations (a tick's include its cold retry after a failed warm solve).

Writes tests/benchmarks/results/plan_quality.json (keyed by the settings).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import yaml  # noqa: E402

from centroidal_lpg.dynamics import G0  # noqa: E402
from centroidal_lpg.mpc import RecedingHorizon  # noqa: E402
from centroidal_lpg.ocp import OcpSettings  # noqa: E402
from centroidal_lpg.robot import load_robot  # noqa: E402
from centroidal_lpg.scenario import load_scenario  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results" / "plan_quality.json"
SCENARIOS = ("flat_walk", "exp1_long_steps", "exp2_stairs", "exp3_handrail")
MIN_NORMAL_SHARE = 1e-3
"""Points carrying less than this fraction of the weight have no meaningful ratio [-]."""


def friction_ratios(trajectory, sequence, weight: float) -> np.ndarray:
    """|f_t| / (mu f_n) of every loaded contact point at every knot [-]."""
    ratios = []
    for k, phase_index in enumerate(trajectory.knot_phases):
        phase = sequence.phases[int(phase_index)]
        for name, forces in trajectory.contact_forces.items():
            patch = phase.contact(name)
            if patch is None:
                continue
            normal = np.asarray(patch.rotation_world)[:, 2]
            for force in forces[k]:
                normal_force = float(force @ normal)
                if normal_force < MIN_NORMAL_SHARE * weight:
                    continue
                tangential = np.linalg.norm(force - normal_force * normal)
                ratios.append(tangential / (patch.friction_coefficient * normal_force))
    return np.asarray(ratios)


def final_rest(trajectory, sequence) -> dict:
    """Normal-force share per foot and CoM offset from the feet's centre at the last knot."""
    phase = sequence.phases[-1]
    feet = [c for c in phase.contacts if "gripper" not in c.effector]
    shares, total = {}, 0.0
    for contact in feet:
        normal = np.asarray(contact.rotation_world)[:, 2]
        shares[contact.effector] = float(np.sum(trajectory.contact_forces[contact.effector][-1] @ normal))
        total += shares[contact.effector]
    centre = np.mean([c.position_world for c in feet], axis=0)
    return {"share": {name: value / total for name, value in shares.items()},
            "com_offset_m": float(np.linalg.norm(trajectory.com[-1, :2] - centre[:2])),
            "com_velocity_m_s": float(np.linalg.norm(trajectory.com_velocity[-1]))}


def run(name: str, settings: OcpSettings, rate: float, horizon: float) -> dict:
    """Tick the receding horizon over scenario ``name``; the measures above."""
    robot = load_robot("talos" if name != "quadruped_walk" else "solo12")
    sequence = load_scenario(name).sequence
    weight = robot.mass * G0
    mpc = RecedingHorizon(robot, settings, horizon_s=horizon)
    mpc.set_sequence(sequence)
    ticks = int(np.floor(sequence.duration * rate)) + 1
    ratios, momentum0, momentum_all, times, iterations, ok, fallbacks = [], [], [], [], [], 0, 0
    last = None
    for tick in range(ticks):
        result = mpc.step(tick / rate)
        ok += result.ok
        fallbacks += result.fallback
        times.append(result.solve_time_s)
        iterations.append(result.iterations)
        if result.trajectory is None:
            continue
        last = result.trajectory
        if result.ok:
            ratios.append(friction_ratios(last, sequence, weight))
        norms = np.linalg.norm(last.angular_momentum, axis=1)
        momentum0.append(norms[0])
        momentum_all.append(norms.max())
    ratios = np.concatenate(ratios) if ratios else np.zeros(0)
    return {"ticks": ticks, "ok": int(ok), "fallbacks": int(fallbacks),
            "solve_median_ms": 1e3 * float(np.median(times)), "solve_p99_ms": 1e3 * float(np.percentile(times, 99)),
            "iterations_median": float(np.median(iterations)), "iterations_max": int(np.max(iterations)),
            "ticks_over_50_iterations": int(np.sum(np.asarray(iterations) > 50)),
            "friction_ratio_max": float(ratios.max()) if len(ratios) else float("nan"),
            "friction_ratio_p99": float(np.percentile(ratios, 99)) if len(ratios) else float("nan"),
            "L_knot0_max": float(np.max(momentum0)), "L_knot0_median": float(np.median(momentum0)),
            "L_all_max": float(np.max(momentum_all)), "final": final_rest(last, sequence)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scenarios", nargs="+", default=list(SCENARIOS))
    parser.add_argument("--rate", type=float, default=20.0)
    parser.add_argument("--horizon", type=float, default=2.0)
    parser.add_argument("--control", choices=("wrench", "forces"), default=None)
    parser.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE",
                        help="OcpSettings overrides, values in YAML (e.g. friction_margin=0.0)")
    args = parser.parse_args()
    overrides = {key: yaml.safe_load(value) for key, value in (item.split("=", 1) for item in args.set)}
    if args.control:
        overrides["control"] = args.control
    settings = OcpSettings.from_yaml(compiled=True, **overrides)
    label = ",".join(f"{k}={v}" for k, v in sorted(overrides.items())) or "config/ocp.yaml"
    results = json.loads(RESULTS.read_text()) if RESULTS.is_file() else {}
    for name in args.scenarios:
        start = time.perf_counter()
        measured = run(name, settings, args.rate, args.horizon)
        measured["load_average"] = os.getloadavg()[0]
        measured["wall_s"] = time.perf_counter() - start
        results.setdefault(label, {})[name] = measured
        print(name, json.dumps(measured), flush=True)
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(results, indent=1, sort_keys=True))


if __name__ == "__main__":
    main()
