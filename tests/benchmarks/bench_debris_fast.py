"""Table II's OCPs per solver configuration, on a fixed seeded sample of crossings.

    python tests/benchmarks/bench_debris_fast.py [--n 8] [--variants table2,fast] [--formulations FWC,CWC,LWC]

Draws ``--n`` seeds per set from ``numpy.random.default_rng(--seed)`` (the same
sample for every variant and every run with the same arguments), solves each
crossing's FWC, CWC and LWC OCPs with each variant's ``DebrisConfig``
(centroidal only, in this process, one after the other) and prints, per
variant, set and formulation: OCP success (solver and consistency check, as
Table II counts it), the median and p90 of the records' ``solve_s`` (the
parameters, including the CWC's alpha tuning and the LWC's double
description, plus the solver; both solves when the fallback ran), the
iteration median, how many solves hit the iteration cap and how many needed
the fallback. The first solve of each OCP size is a warm-up, not timed
(it builds or loads the compiled functions). Writes
``tests/benchmarks/results/debris_fast.json``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "src"))
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from centroidal_lpg.experiments.debris import RANGES  # noqa: E402
from centroidal_lpg.experiments.debris_run import FORMULATIONS, DebrisConfig, DebrisWorker, fast_config  # noqa: E402

RESULTS = ROOT / "tests" / "benchmarks" / "results"
FAST = fast_config(DebrisConfig(with_ik=False))
VARIANTS = {
    "table2": DebrisConfig(with_ik=False),
    "ipopt-compiled": dataclasses.replace(FAST, solver_by_formulation=(), fallback_solver=None),
    "fatrop": dataclasses.replace(FAST, solver="fatrop"),
    "fast": FAST,
}
"""``table2``: the recorded Table II (ipopt, interpreted); ``fast``: compiled,
CWC on fatrop (ipopt after a fatrop failure), FWC and LWC on ipopt;
``ipopt-compiled``: the same with ipopt for all; ``fatrop``: fatrop for all,
ipopt after a failure."""


def sample(count: int, seed: int) -> list[tuple[str, int]]:
    """``count`` seeds per set of the 1000 of Table II, drawn once, interleaved."""
    rng = np.random.default_rng(seed)
    seeds = {name: sorted(rng.choice(1000, size=count, replace=False).tolist()) for name in RANGES}
    return [(name, seeds[name][k]) for k in range(count) for name in RANGES]


def run_variant(config: DebrisConfig, crossings: list[tuple[str, int]], formulations: list[str]) -> list[dict]:
    """One row per (crossing, formulation): the OCP fields of a Table II record."""
    worker = DebrisWorker(config)
    warm = worker.sequence(*crossings[0])
    for formulation in formulations:  # build / load the compiled functions, tune nothing
        worker.solve(formulation, warm)
    rows = []
    for set_name, seed in crossings:
        sequence = worker.sequence(set_name, seed)
        for formulation in formulations:
            _, fields = worker.solve(formulation, sequence)
            rows.append({"set": set_name, "seed": seed, "formulation": formulation, **fields})
    return rows


def statistics(rows: list[dict], cap: int) -> dict:
    """Success, solve-time median / p90 [s], iterations, caps and fallbacks of some rows."""
    times = np.array([r["solve_s"] for r in rows])
    return {"n": len(rows), "ocp_success": sum(bool(r["ocp_success"]) for r in rows),
            "solve_s_median": float(np.median(times)), "solve_s_p90": float(np.percentile(times, 90)),
            "setup_s_median": float(np.median([r["setup_s"] for r in rows])),
            "iterations_median": float(np.median([r["iterations"] for r in rows])),
            "iteration_caps": sum(r["iterations"] >= cap or r.get("first_iterations", 0) >= cap for r in rows),
            "fallbacks": sum(bool(r.get("fallback")) for r in rows)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--n", type=int, default=8, help="crossings per set")
    parser.add_argument("--seed", type=int, default=21, help="seed of the sample")
    parser.add_argument("--variants", default="table2,fast")
    parser.add_argument("--formulations", default=",".join(FORMULATIONS))
    args = parser.parse_args()
    crossings = sample(args.n, args.seed)
    formulations = args.formulations.split(",")
    result = {"sample": crossings, "load_average_start": os.getloadavg(), "variants": {}}
    print(f"{'variant':>15} {'set':>9} {'form':>4} {'ok':>6} {'median':>7} {'p90':>7} {'setup':>6} "
          f"{'iter':>5} {'caps':>4} {'fallb':>5}")
    for name in args.variants.split(","):
        config = VARIANTS[name]
        start = time.perf_counter()
        rows = run_variant(config, crossings, formulations)
        cap = config.ocp_settings("FWC").max_iterations
        table = {}
        for set_name in RANGES:
            for formulation in formulations:
                cell = statistics([r for r in rows if r["set"] == set_name and r["formulation"] == formulation], cap)
                table[f"{set_name}/{formulation}"] = cell
                print(f"{name:>15} {set_name:>9} {formulation:>4} {cell['ocp_success']:>3}/{cell['n']:<2} "
                      f"{cell['solve_s_median']:7.3f} {cell['solve_s_p90']:7.3f} {cell['setup_s_median']:6.3f} "
                      f"{cell['iterations_median']:5.0f} {cell['iteration_caps']:>4} {cell['fallbacks']:>5}")
        result["variants"][name] = {"config": config.key, "wall_s": time.perf_counter() - start, "cells": table,
                                    "rows": rows}
    result["load_average_end"] = os.getloadavg()
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "debris_fast.json").write_text(json.dumps(result, indent=1))
    print(f"wrote {RESULTS / 'debris_fast.json'}; load average {result['load_average_start'][0]:.1f} -> "
          f"{result['load_average_end'][0]:.1f}")


if __name__ == "__main__":
    main()
