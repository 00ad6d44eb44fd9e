"""Benchmark of the CWC approximation (issue 4, paper Sec. IV).

    python tests/benchmarks/bench_cwc.py [--repeats 200] [--quick]

For TALOS with 2, 3 and 4 contacts (and 2 non-coplanar contacts on a step):
median time to build the quadratic cone against the double description of
the linear CWC (exact arithmetic, and floating point when cdd succeeds)
with its inequality count; then, per alpha, the fraction of sampled
boundary wrenches inside the exact CWC and the volume relative to it, and
the alpha found by the on-line dichotomy. Writes
tests/benchmarks/results/cwc.json.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # tiny matrices: BLAS threads only add latency

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import time  # noqa: E402
from dataclasses import asdict  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

from centroidal_lpg.cwc import ExactCwc, build_quadratic_cwc_from_contacts, tune_alpha  # noqa: E402
from centroidal_lpg.cwc.analysis import alpha_rows, cross_section  # noqa: E402
from centroidal_lpg.cwc.examples import talos_stance, talos_step_stance  # noqa: E402
from centroidal_lpg.cwc.linear import linear_cwc_from_rays  # noqa: E402
from centroidal_lpg.cwc.rays import wrench_rays  # noqa: E402
from centroidal_lpg.exceptions import SolverError  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results" / "cwc.json"
ALPHAS = (1.0, 0.5, 0.3, 0.2)
BUILD_TARGET_S = 5e-3


def median_time(function, repeats: int) -> tuple[float, float, float]:
    """Median and 90th percentile wall time [s] of ``function()``, and its
    median CPU time [s] (what the wall time would be on an idle core)."""
    wall, cpu = [], []
    for _ in range(repeats):
        start, start_cpu = time.perf_counter(), time.process_time()
        function()
        wall.append(time.perf_counter() - start)
        cpu.append(time.process_time() - start_cpu)
    return float(np.median(wall)), float(np.percentile(wall, 90)), float(np.median(cpu))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=200, help="builds timed per stance")
    parser.add_argument("--dd-repeats", type=int, default=3, help="double descriptions timed per stance")
    parser.add_argument("--quick", action="store_true", help="fewer samples (smoke run)")
    args = parser.parse_args()
    volume_samples, boundary_samples = (200, 50) if args.quick else (1000, 200)
    stances = [talos_stance(2), talos_step_stance(), talos_stance(3), talos_stance(4)]
    build_rows, alpha_table, tuning_rows = [], [], []
    for stance in tqdm(stances, desc="stances"):
        contacts = stance.contacts
        count = len(stance.effectors)
        build_quadratic_cwc_from_contacts(contacts)  # warm-up (imports, first ProxSuite call)
        build_s, build_p90_s, build_cpu_s = median_time(lambda: build_quadratic_cwc_from_contacts(contacts),
                                                        args.repeats)
        cone = build_quadratic_cwc_from_contacts(contacts)
        rays = wrench_rays(contacts)
        dd_s, _, dd_cpu_s = median_time(lambda: linear_cwc_from_rays(rays, contacts.reference_point), args.dd_repeats)
        linear = linear_cwc_from_rays(rays, contacts.reference_point)
        try:
            start = time.perf_counter()
            floating = linear_cwc_from_rays(rays, contacts.reference_point, arithmetic="float")
            dd_float_s, float_inequalities, float_status = time.perf_counter() - start, floating.inequality_count, "ok"
        except SolverError as error:
            dd_float_s, float_inequalities, float_status = None, None, error.status
        build_rows.append({
            "contacts": count, "stance": stance.name, "points": contacts.size, "rays": rays.shape[1],
            "build_s": build_s, "build_p90_s": build_p90_s, "build_cpu_s": build_cpu_s, "direction_updates": cone.direction_updates,
            "ellipsoid_iterations": cone.ellipsoid_iterations, "guaranteed_alpha": cone.guaranteed_alpha,
            "outer_inflation": cone.outer_inflation, "dd_s": dd_s, "dd_cpu_s": dd_cpu_s, "dd_inequalities": linear.inequality_count,
            "dd_float_s": dd_float_s, "dd_float_inequalities": float_inequalities, "dd_float_status": float_status,
        })
        exact = ExactCwc(contacts)
        section = cross_section(cone, exact, linear, stance.gravity_wrench, ALPHAS)
        for row in alpha_rows(cone, exact, section, ALPHAS, boundary_samples, volume_samples, seed=0):
            alpha_table.append({"contacts": count, "stance": stance.name, **asdict(row)})
        start = time.perf_counter()
        tuning = tune_alpha(cone, exact)
        tuning_rows.append({"contacts": count, "stance": stance.name, "alpha": tuning.alpha,
                            "lower_inside": tuning.lower_inside, "socp_solves": tuning.socp_solves,
                            "time_s": time.perf_counter() - start})
    print(f"\n{'stance':34s} {'rays':>4s} {'build ms':>8s} {'p90 ms':>7s} {'cpu ms':>6s} {'DD ms':>8s} {'DD ineq':>7s} "
          f"{'float DD':>12s} {'alpha_g':>7s} {'inflate':>7s}")
    for row in build_rows:
        floating = (f"{row['dd_float_inequalities']} ineq" if row["dd_float_status"] == "ok"
                    else row["dd_float_status"][:12])
        print(f"{row['stance']:34s} {row['rays']:4d} {1e3 * row['build_s']:8.2f} {1e3 * row['build_p90_s']:7.2f} "
              f"{1e3 * row['build_cpu_s']:6.2f} "
              f"{1e3 * row['dd_s']:8.1f} {row['dd_inequalities']:7d} {floating:>12s} "
              f"{row['guaranteed_alpha']:7.3f} {row['outer_inflation']:7.3f}")
    print(f"\n{'stance':34s} {'alpha':>5s} {'inside':>7s} {'volume':>8s} {'2D in':>6s} {'2D area':>7s}")
    for row in alpha_table:
        print(f"{row['stance']:34s} {row['alpha']:5.2f} {row['inside_fraction']:7.1%} {row['volume_ratio']:8.3g} "
              f"{row['section_inside_fraction']:6.0%} {row['section_area_ratio']:7.2f}")
    print(f"\n{'stance':34s} {'tuned alpha':>11s} {'SOCPs':>6s} {'time s':>7s}")
    for row in tuning_rows:
        print(f"{row['stance']:34s} {row['alpha']:11.3f} {row['socp_solves']:6d} {row['time_s']:7.2f}")
    flat_two = build_rows[0]
    target_met = flat_two["build_s"] <= BUILD_TARGET_S
    print(f"\ntarget: build <= {1e3 * BUILD_TARGET_S:.0f} ms with 2 contacts: median wall "
          f"{1e3 * flat_two['build_s']:.2f} ms -> {'met' if target_met else 'NOT met'} "
          f"(CPU {1e3 * flat_two['build_cpu_s']:.2f} ms, load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps({
        "command": "python tests/benchmarks/bench_cwc.py" + (" --quick" if args.quick else ""),
        "machine": {"python": platform.python_version(), "processor": platform.processor() or platform.machine(),
                    "cpus": os.cpu_count(), "load_average_1min": os.getloadavg()[0],
                    "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS")},
        "repeats": args.repeats, "volume_samples": volume_samples, "boundary_samples": boundary_samples, "seed": 0,
        "target": {"build_s_two_contacts": BUILD_TARGET_S, "met": target_met,
                   "cpu_met": flat_two["build_cpu_s"] <= BUILD_TARGET_S},
        "build": build_rows, "alpha": alpha_table, "tuning": tuning_rows,
    }, indent=1))
    print(f"wrote {RESULTS}")


if __name__ == "__main__":
    main()
