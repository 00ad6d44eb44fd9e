"""Benchmark of the minimum-norm force distribution (``cwc/dual_newton.py``).

    python tests/benchmarks/bench_distribution.py [--wrenches 400]

On seeded wrenches of random loaded forces (``examples.loaded_unit_wrenches``)
for the TALOS feet, feet + grippers and a two-point contact: the Newton steps
each needs from the least-norm start (steps of one), its agreement with
Clarabel's SOCP, and the time per wrench of the compiled Newton solve called
through ctypes (``NativeFunction``), through CasADi's own call of the same
library, and of the SOCP. Writes tests/benchmarks/results/distribution.json.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import casadi as ca  # noqa: E402
import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

from centroidal_lpg.cwc import ExactCwc  # noqa: E402
from centroidal_lpg.cwc.dual_newton import (NEWTON_CALLS, NEWTON_STEPS, RESIDUAL_TOLERANCE,  # noqa: E402
                                            PaddedNewton, newton_distribution_function)
from centroidal_lpg.cwc.examples import loaded_unit_wrenches, talos_stance, two_point_contacts  # noqa: E402
from centroidal_lpg.ocp.compiled import NativeFunction  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results" / "distribution.json"


def steps_needed(exact: ExactCwc, wrenches: np.ndarray, limit: int = 12) -> list[int]:
    """Newton steps to a residual within tolerance, per wrench (limit + 1: not converged)."""
    one_step = newton_distribution_function(exact.contacts.size, 1)
    counts = []
    for wrench in exact._to_reduced(wrenches):
        multiplier, restart, count = np.zeros(6), 1.0, limit + 1
        for step in range(1, limit + 1):
            multiplier, _, residual = one_step(exact._reduced_wrench_map, exact.contacts.normals_world.T,
                                               exact.contacts.mu, wrench, multiplier, restart)
            restart = 0.0
            if float(residual) <= RESIDUAL_TOLERANCE:
                count = step
                break
        counts.append(count)
    return counts


def per_wrench_s(solve, wrenches: np.ndarray, repeats: int = 3) -> float:
    """Median over repeats of the time per wrench of ``solve(wrenches)`` [s]."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        solve(wrenches)
        times.append((time.perf_counter() - start) / len(wrenches))
    return float(np.median(times))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--wrenches", type=int, default=400, help="seeded wrenches per contact set")
    args = parser.parse_args()
    sets = {"feet": talos_stance(2).contacts, "feet + grippers": talos_stance(4).contacts,
            "two points (5D span)": two_point_contacts()}
    rows = []
    for name, contacts in tqdm(sets.items(), desc="contact sets"):
        exact = ExactCwc(contacts)
        wrenches = loaded_unit_wrenches(contacts, np.random.default_rng(2), args.wrenches)
        function = newton_distribution_function(contacts.size)
        compiled = NativeFunction(function)
        native = PaddedNewton(compiled, contacts.size)
        through_casadi = PaddedNewton(ca.external(function.name(), str(compiled.library_path)), contacts.size)
        map_, normals, mu = exact._reduced_wrench_map, contacts.normals_world, contacts.mu
        reduced = exact._to_reduced(wrenches)
        forces, residuals = native(map_, normals, mu, reduced)
        socp = [exact.distribution(w) for w in wrenches]
        agree = [np.abs(f - d.forces_world).max() for f, d, r in zip(forces, socp, residuals)
                 if d is not None and r <= RESIDUAL_TOLERANCE]
        counts = steps_needed(exact, wrenches)
        rows.append({
            "contact_set": name, "points": contacts.size, "wrenches": len(wrenches),
            "steps_histogram": np.bincount(counts).tolist(), "max_steps": int(max(counts)),
            "within_one_call": float(np.mean(np.asarray(counts) <= NEWTON_STEPS)),
            "converged": int(np.sum(residuals <= RESIDUAL_TOLERANCE)),
            "socp_feasible": int(sum(d is not None for d in socp)),
            "max_force_difference_to_socp": float(max(agree)),
            "native_s": per_wrench_s(lambda w: native(map_, normals, mu, w), reduced),
            "casadi_call_s": per_wrench_s(lambda w: through_casadi(map_, normals, mu, w), reduced),
            "socp_s": per_wrench_s(lambda w: [exact.distribution(x) for x in w], wrenches),
        })
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps({"newton_steps_per_call": NEWTON_STEPS, "newton_calls": NEWTON_CALLS,
                                   "load_average": os.getloadavg(), "rows": rows}, indent=2))
    print(f"\n{'contact set':22} {'pts':>3} {'n':>4} {'max steps':>9} {'<= 4':>6} {'conv/feas':>10} "
          f"{'|f - socp|':>10} {'native':>9} {'casadi':>9} {'socp':>9}")
    for r in rows:
        print(f"{r['contact_set']:22} {r['points']:3d} {r['wrenches']:4d} {r['max_steps']:9d} "
              f"{r['within_one_call'] * 100:5.0f}% {r['converged']:4d}/{r['socp_feasible']:<5d} "
              f"{r['max_force_difference_to_socp']:10.1e} {r['native_s'] * 1e6:7.1f}us "
              f"{r['casadi_call_s'] * 1e6:7.1f}us {r['socp_s'] * 1e6:7.1f}us")
    print(f"wrote {RESULTS}")


if __name__ == "__main__":
    main()
