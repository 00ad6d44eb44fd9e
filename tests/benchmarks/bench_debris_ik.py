"""The whole-body IK on the debris runs it failed (issue 7), against a seeded
sample of those it tracked: does an IK or a plan change fix failures
without new ones?

    python tests/benchmarks/bench_debris_ik.py [--sample 30] [--workers 2]
        [--of-weights PROXY,L] [--weights PROXY,L]

The runs come from the committed Table II records
(``tests/benchmarks/results/paper/debris_records.jsonl``, those made with
the OCP weights ``--of-weights``, by default ``DebrisConfig``'s): every OCP
success whose IK failed, and ``--sample`` of the IK successes drawn with a
fixed seed. Each run's OCP is solved again as the debris benchmark solved
it (or with the OCP weights ``--weights``: weight_proxy and
weight_angular_momentum), checked as the benchmark checks it, and tracked by
every IK variant of ``variants()`` (``config/ik.yaml`` with overrides). Each
plan is also measured for what it asks of the legs (the lowest CoM height
above the stance sole, the largest angular momentum). Prints one table per
variant and writes ``tests/benchmarks/results/debris_ik.json``.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import json  # noqa: E402
from multiprocessing import get_context  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

from centroidal_lpg.experiments.debris_run import (DebrisConfig, DebrisWorker,  # noqa: E402
                                                   read_records)
from wb_ik import IkSettings, WholeBodyIk  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
RECORDS = RESULTS / "paper" / "debris_records.jsonl"
SAMPLE_SEED = 12345


def variants() -> dict[str, IkSettings]:
    """The IK variants compared: without the contact projection (IK revision 1) and as configured."""
    configured = IkSettings.from_yaml()
    unprojected = dataclasses.replace(configured, contact=dataclasses.replace(configured.contact,
                                                                              projection_iterations=0))
    return {"no contact projection (revision 1)": unprojected, "config/ik.yaml": configured}


def chosen_runs(records: list[dict], sample: int) -> list[dict]:
    """Every recorded IK failure of an OCP success, and ``sample`` seeded IK successes."""
    failed, tracked = [], []
    for record in records:
        for formulation, result in record["results"].items():
            if result.get("ocp_success"):
                run = {"set": record["set"], "seed": record["seed"], "formulation": formulation,
                       "config": record["config"],
                       "recorded_com_rms_m": result["ik_com_rms_m"], "recorded_ik_success": result["ik_success"]}
                (tracked if result["ik_success"] else failed).append(run)
    picked = np.random.default_rng(SAMPLE_SEED).choice(len(tracked), size=min(sample, len(tracked)), replace=False)
    return failed + [tracked[i] for i in sorted(picked)]


_WORKERS: dict[str, DebrisWorker] = {}  # by the records' config: each solves as its records were solved
_IKS: dict[str, WholeBodyIk] = {}


def _worker(key: dict) -> DebrisWorker:
    name = json.dumps(key, sort_keys=True)
    if name not in _WORKERS:
        _WORKERS[name] = DebrisWorker(DebrisConfig.from_key(key))
        if not _IKS:
            _IKS.update({label: WholeBodyIk(_WORKERS[name].robot, settings) for label, settings in variants().items()})
    return _WORKERS[name]


def _track(run: dict) -> dict:
    """The run's OCP solved again as it was for its record (or with other
    weights), checked as the runner checks it, then tracked by every variant."""
    worker = _worker(run["config"])
    sequence = worker.sequence(run["set"], run["seed"])
    solution, fields = worker.solve(run["formulation"], sequence)
    row = {**{k: v for k, v in run.items() if k != "config"}, "iterations": fields["iterations"],
           "ocp_success": fields["ocp_success"]}
    if not row["ocp_success"]:
        return {**row, "variants": {}}
    return {**row, **plan_kinematics(sequence, solution.trajectory),
            "variants": {name: worker.track(sequence, solution.trajectory, ik) for name, ik in _IKS.items()}}


def plan_kinematics(sequence, trajectory, step_s: float = 0.02) -> dict:
    """What in a centroidal plan asks the most of the legs: the lowest CoM
    height above the stance sole in single support (in the sole's frame) [m],
    and the largest angular momentum component [kg m^2/s]."""
    lowest = np.inf
    for time_s in np.arange(trajectory.times[0], trajectory.times[-1], step_s):
        contacts = sequence.phase_at(float(time_s)).contacts
        if len(contacts) == 1:
            sole = contacts[0]
            com_in_sole = np.asarray(sole.rotation_world).T @ (trajectory.state_at(float(time_s)).com - sole.position_world)
            lowest = min(lowest, float(com_in_sole[2]))
    return {"stance_com_height_min_m": lowest, "angular_momentum_max": float(np.abs(trajectory.angular_momentum).max())}


def summary(rows: list[dict], name: str) -> dict:
    """Pass counts and worst tracking of one variant over the failing and the sample runs."""
    out = {}
    for group, was_tracked in (("recorded_failures", False), ("recorded_successes", True)):
        group_rows = [row for row in rows if row["recorded_ik_success"] is was_tracked]
        plans = [row for row in group_rows if row["ocp_success"]]
        results = [row["variants"][name] for row in plans]
        if not results:
            continue
        out[group] = {
            "runs": len(group_rows), "ocp_success": len(plans), "ik_success": sum(r["ik_success"] for r in results),
            "stance_com_height_min_median_m": float(np.median([row["stance_com_height_min_m"] for row in plans])),
            "angular_momentum_max_median": float(np.median([row["angular_momentum_max"] for row in plans])),
            "com_rms_max_m": max(r["ik_com_rms_m"] for r in results),
            "com_rms_mean_m": float(np.mean([r["ik_com_rms_m"] for r in results])),
            "contact_drift_max_m": max(r["ik_contact_drift_m"] for r in results),
            "touchdown_error_max_m": max(r["ik_touchdown_error_m"] for r in results),
            "limit_violations": sum(r["ik_limit_violations"] for r in results),
            "torque_ratio_median": float(np.median([r["ik_torque_ratio_max"] for r in results])),
            "ik_s_median": float(np.median([r["ik_s"] for r in results])),
            "still_failing": [f"{row['set']} {row['seed']} {row['formulation']}: {', '.join(row['variants'][name]['ik_reasons'])}"
                              for row in plans if not row["variants"][name]["ik_success"]],
            "ocp_failing": [f"{row['set']} {row['seed']} {row['formulation']}" for row in group_rows
                            if not row["ocp_success"]]}
    return out


def _weights(text: str) -> tuple[float, float]:
    proxy, momentum = (float(value) for value in text.split(","))
    return proxy, momentum


def _weights_of(key: dict) -> tuple[float, float]:
    """(weight_proxy, weight_angular_momentum) a record was solved with."""
    config = DebrisConfig.from_key(key)
    return config.weight_proxy, config.weight_angular_momentum


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--sample", type=int, default=30, help="recorded IK successes re-tracked")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--of-weights", type=_weights, default=None, metavar="PROXY,L",
                        help="study the records made with these OCP weights (default: DebrisConfig's, "
                             "or every record while there are none of them)")
    parser.add_argument("--weights", type=_weights, default=None, metavar="PROXY,L",
                        help="solve the runs with these OCP weights (default: their records')")
    args = parser.parse_args()
    records = read_records(RECORDS)
    wanted = args.of_weights or _weights_of(DebrisConfig().key)
    records = [r for r in records if _weights_of(r["config"]) == wanted] or (records if args.of_weights is None else [])
    if not records:
        raise SystemExit(f"no record in {RECORDS} was made with the OCP weights {wanted}")
    runs = chosen_runs(records, args.sample)
    if args.weights is not None:
        for run in runs:
            run["config"] = {**run["config"], "weight_proxy": args.weights[0], "weight_angular_momentum": args.weights[1]}
    with get_context("spawn").Pool(args.workers) as pool:
        rows = list(tqdm(pool.imap(_track, runs), total=len(runs), desc="debris IK", unit="run"))
    result = {"records": str(RECORDS.relative_to(RESULTS.parent.parent.parent)), "sample_seed": SAMPLE_SEED,
              "records_ocp_weights": wanted, "solved_with_ocp_weights": args.weights or wanted,
              "ik_fingerprints": {name: settings.fingerprint for name, settings in variants().items()},
              "summary": {name: summary(rows, name) for name in variants()}, "runs": rows}
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "debris_ik.json").write_text(json.dumps(result, indent=2))
    for name, groups in result["summary"].items():
        print(f"\n{name} ({result['ik_fingerprints'][name]})")
        for group, s in groups.items():
            print(f"  {group:19} OCP {s['ocp_success']:3d} / {s['runs']:3d}, IK {s['ik_success']:3d} pass; CoM RMS max {s['com_rms_max_m'] * 1e3:5.1f} mm, "
                  f"mean {s['com_rms_mean_m'] * 1e3:4.2f} mm; drift max {s['contact_drift_max_m'] * 1e3:4.2f} mm; "
                  f"touch-down max {s['touchdown_error_max_m'] * 1e3:4.1f} mm; limit violations {s['limit_violations']}; "
                  f"torque ratio median {s['torque_ratio_median']:.1f}; IK {s['ik_s_median']:.2f} s")
            print(f"  {'':19} plans: lowest CoM over the stance sole, median {s['stance_com_height_min_median_m']:.3f} m; "
                  f"largest |L|, median {s['angular_momentum_max_median']:.0f} kg m^2/s")
            for failing in s["still_failing"]:
                print(f"      failing: {failing}")
            for failing in s["ocp_failing"]:
                print(f"      OCP failing: {failing}")
    print(f"wrote {RESULTS / 'debris_ik.json'}")


if __name__ == "__main__":
    main()
