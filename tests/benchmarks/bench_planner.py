"""Contact planner benchmark (issue 22): the Table II debris fields given as stones only.

Per set (simple, difficult) and seed: the planner plans the crossing from the
stones (``centroidal_lpg.experiments.debris_terrain``), then the Table II
offline pipeline (``DebrisWorker``: the CWC OCP with ipopt and its consistency
check, then the whole-body IK at 100 Hz) runs it; the generator's own
footholds of the same field run through the same pipeline as the baseline.
Planning time is the wall time of ``SurfacePlanner.plan`` (terrain already
validated; its validation is timed apart). Also the planning time of the
stairs (10, 15 cm) and of a gap.

Run: python tests/benchmarks/bench_planner.py [--count 20] [--pipeline-count N] [--no-pipeline]
Writes tests/benchmarks/results/planner.json (records beside it in
planner_records.jsonl: a run resumes the fields already done with the same config).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from centroidal_lpg.exceptions import PlanError  # noqa: E402
from centroidal_lpg.experiments.debris import DebrisTiming  # noqa: E402
from centroidal_lpg.experiments.debris_run import DebrisConfig, DebrisWorker  # noqa: E402
from centroidal_lpg.robot import load_robot_config  # noqa: E402
from contact_planner import (PlannerSettings, PlanningError, RobotReach, SurfacePlanner, Timing,  # noqa: E402
                             make_terrain)
from centroidal_lpg.experiments.debris_terrain import debris_terrain
from contact_planner.scenarios import standing_start, stairs_goal, stairs_terrain  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
SETS = ("simple", "difficult")
FORMULATION = "CWC"
"""Table II's quadratic centroidal wrench cone, the suite's default control."""


def planner_settings() -> PlannerSettings:
    """The planner's defaults with the debris benchmark's phase durations."""
    t = DebrisTiming()
    return PlannerSettings(timing=Timing(t.initial, t.swing, t.support, t.final))


def run_pipeline(worker: DebrisWorker, sequence) -> dict:
    """OCP (+ consistency) and IK fields of one crossing; never raises."""
    out: dict = {"ocp_success": False, "ik_success": False}
    try:
        solution, fields = worker.solve(FORMULATION, sequence)
        out.update(ocp_success=bool(fields["ocp_success"]), solve_s=fields["solve_s"],
                   reason=fields.get("reason", ""))
        if fields["ocp_success"]:
            tracked = worker.track(sequence, solution.trajectory)
            out.update(ik_success=bool(tracked["ik_success"]), ik_reasons=tracked["ik_reasons"],
                       ik_com_rms_m=tracked["ik_com_rms_m"])
    except PlanError as error:
        out["reason"] = f"plan_{error.reason}"
    except Exception as error:  # a field must never stop the benchmark
        out["reason"] = f"exception_{type(error).__name__}: {error}"
    return out


def field_record(planner: SurfacePlanner, worker: DebrisWorker | None, set_name: str, seed: int) -> dict:
    """Planned and generator crossings of one field."""
    start = time.perf_counter()
    terrain, goal, _ = debris_terrain(set_name, seed)
    terrain_s = time.perf_counter() - start
    record: dict = {"set": set_name, "seed": seed, "terrain_s": terrain_s, "surfaces": len(terrain.surfaces)}
    start = time.perf_counter()
    try:
        plan = planner.plan(terrain, standing_start(), goal)
        record["planning_s"] = time.perf_counter() - start
        sequence = plan.to_sequence()
        record.update(plan_success=True, steps=len(plan.steps), attempts=plan.attempts,
                      search_s=plan.search_s, placement_s=plan.placement_s,
                      stones_used=len({s.surface for s in plan.steps} - {len(terrain.surfaces) - 1}))
    except (PlanningError, PlanError) as error:
        record.update(planning_s=time.perf_counter() - start, plan_success=False, plan_reason=error.reason)
        sequence = None
    if worker is not None:
        record["planned"] = run_pipeline(worker, sequence) if sequence is not None else \
            {"ocp_success": False, "ik_success": False, "reason": "no_plan"}
        record["generator"] = run_pipeline(worker, worker.sequence(set_name, seed))
    return record


def summarize(records: list[dict]) -> dict:
    """Per set: the issue's fields for the planned crossings and for the generator's footholds
    (the OCP and IK ones over the fields the pipeline ran on, ``n_pipeline``)."""
    summary = {}
    for set_name in SETS:
        rows = [r for r in records if r["set"] == set_name]
        if not rows:
            continue
        times = np.array([r["planning_s"] for r in rows])
        planned = {"n": len(rows), "planning_s_median": float(np.median(times)),
                   "planning_s_p99": float(np.percentile(times, 99)), "planning_s_max": float(times.max()),
                   "plan_success": float(np.mean([r["plan_success"] for r in rows])),
                   "steps_median": float(np.median([r["steps"] for r in rows if r["plan_success"]] or [np.nan])),
                   "plan_failures": sorted(f"{r['seed']}:{r['plan_reason']}" for r in rows if not r["plan_success"])}
        generator = {"n": len(rows), "planning_s_median": None, "planning_s_p99": None, "plan_success": 1.0,
                     "steps_median": 12.0}
        ran = [r for r in rows if "planned" in r]
        if ran:
            for target, key in ((planned, "planned"), (generator, "generator")):
                results = [r[key] for r in ran]
                target["n_pipeline"] = len(ran)
                target["ocp_success"] = float(np.mean([x["ocp_success"] for x in results]))
                target["pipeline_success"] = float(np.mean([x["ocp_success"] and x["ik_success"] for x in results]))
                target["pipeline_failures"] = sorted(
                    f"{r['seed']}:{x.get('reason') or ','.join(x.get('ik_reasons', []))}"
                    for r, x in zip(ran, results) if not (x["ocp_success"] and x["ik_success"]))
        summary[set_name] = {**planned, "generator_footholds": generator}
    return summary


def scenario_times(planner: SurfacePlanner, repeats: int) -> dict:
    """Planning time of the stairs and a gap (median of ``repeats``)."""
    gap = make_terrain([{"vertices": [[-0.3, -0.4, 0], [0.3, -0.4, 0], [0.3, 0.4, 0], [-0.3, 0.4, 0]]},
                        {"vertices": [[0.9, -0.4, 0], [1.6, -0.4, 0], [1.6, 0.4, 0], [0.9, 0.4, 0]]}])
    cases = {"stairs_10cm": (stairs_terrain(rise=0.10), stairs_goal()),
             "stairs_15cm": (stairs_terrain(rise=0.15), stairs_goal()), "gap_60cm": (gap, np.array([1.25, 0.0]))}
    out = {}
    for name, (terrain, goal) in cases.items():
        times, steps = [], 0
        for _ in range(repeats):
            start = time.perf_counter()
            steps = len(planner.plan(terrain, standing_start(), goal).steps)
            times.append(time.perf_counter() - start)
        out[name] = {"planning_s_median": float(np.median(times)), "steps": steps, "repeats": repeats}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=20, help="fields per set (seeds 0 .. count - 1)")
    parser.add_argument("--pipeline-count", type=int, help="fields per set the OCP and IK run on (the first "
                        "ones; default: all)")
    parser.add_argument("--no-pipeline", action="store_true", help="planning only (no OCP, no IK)")
    args = parser.parse_args()
    pipeline = not args.no_pipeline
    pipeline_count = 0 if not pipeline else args.count if args.pipeline_count is None else args.pipeline_count
    load_start = os.getloadavg()
    planner = SurfacePlanner(load_robot_config("talos"), RobotReach.load("talos"), planner_settings())
    worker = DebrisWorker(DebrisConfig()) if pipeline else None
    config = {"formulation": FORMULATION, "pipeline": pipeline, "planner": repr(planner.settings),
              "debris": DebrisConfig().key if pipeline else None}
    records_path = RESULTS / "planner_records.jsonl"
    done = {}
    if records_path.is_file():
        for line in records_path.read_text().splitlines():
            record = json.loads(line)
            if record.get("config") == config and ("planned" in record or record["seed"] >= pipeline_count):
                done[(record["set"], record["seed"])] = record
    terrain, goal, _ = debris_terrain("simple", 0)
    planner.plan(terrain, standing_start(), goal)  # warm-up: imports and caches out of the timings
    records = []
    for seed in range(args.count):
        for set_name in SETS:
            record = done.get((set_name, seed))
            if record is None:
                record = {**field_record(planner, worker if seed < pipeline_count else None, set_name, seed),
                          "config": config}
                with records_path.open("a") as sink:
                    sink.write(json.dumps(record) + "\n")
                fields = f"planned {record['plan_success']} in {record['planning_s'] * 1e3:.0f} ms"
                if "planned" in record:
                    fields += f", pipeline {record['planned']['ocp_success'] and record['planned']['ik_success']}" \
                              f", generator {record['generator']['ocp_success'] and record['generator']['ik_success']}"
                print(f"{set_name} {seed}: {fields}", flush=True)
            records.append(record)
    summary = summarize(records)
    payload = {"debris": summary, "scenarios": scenario_times(planner, 10), "count_per_set": args.count,
               "config": config, "date_utc": time.strftime("%Y-%m-%d %H:%M", time.gmtime()),
               "load_average_start": load_start, "load_average_end": os.getloadavg(),
               "cpus": os.cpu_count(), "machine": platform.machine(),
               "commit": subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                                        cwd=RESULTS).stdout.strip(),
               "command": "python tests/benchmarks/bench_planner.py --count %d%s"
                          % (args.count, f" --pipeline-count {pipeline_count}" if pipeline else " --no-pipeline")}
    (RESULTS / "planner.json").write_text(json.dumps(payload, indent=2) + "\n")
    print(f"\n{'set':10} {'who':10} {'n':>4} {'plan ms med':>11} {'p99':>6} {'plan ok':>8} {'n OCP':>6} "
          f"{'OCP ok':>7} {'OCP+IK ok':>9}")
    for set_name, row in summary.items():
        for who, values in (("planner", row), ("generator", row["generator_footholds"])):
            med = "-" if values["planning_s_median"] is None else f"{values['planning_s_median'] * 1e3:.0f}"
            p99 = "-" if values["planning_s_p99"] is None else f"{values['planning_s_p99'] * 1e3:.0f}"
            print(f"{set_name:10} {who:10} {values['n']:4d} {med:>11} {p99:>6} {values['plan_success']:8.2f} "
                  f"{values.get('n_pipeline', 0):6d} {values.get('ocp_success', float('nan')):7.2f} {values.get('pipeline_success', float('nan')):9.2f}")
    for name, row in payload["scenarios"].items():
        print(f"{name}: {row['steps']} steps planned in {row['planning_s_median'] * 1e3:.0f} ms (median of {row['repeats']})")


if __name__ == "__main__":
    main()
