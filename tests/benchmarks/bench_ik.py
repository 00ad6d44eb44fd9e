"""Benchmark of the second-order whole-body IK (issue 6): step time and tracking.

    python tests/benchmarks/bench_ik.py [--quick]

For each robot, every motion of ``wb_ik.motions.MOTIONS`` (on the
quasi-static reference of ``wb_ik.reference``) and every scenario of
``config/scenarios`` and sequence of ``wb_ik.motions.LPG_MOTIONS`` for that
robot on the LPG's OCP plan, is
tracked at 200 Hz (the OCP is solved once per scenario, offline, before). Each step is timed (wall clock and thread CPU time; the
first 5 steps of a motion, which build the QPs, are left out). Writes
``tests/benchmarks/results/ik.json`` (per robot: ``step_median_s``,
``step_p99_s`` and one tracking row per motion) and ``ik.png`` (CoM and feet
of TALOS on the first LPG plan, else on the first motion). ``--quick`` tracks the first motion per robot only.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # small matrices: BLAS threads only add latency

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

from centroidal_lpg.robot import CONFIG_DIR, load_robot  # noqa: E402
from centroidal_lpg.scenario import load_scenario  # noqa: E402
from wb_ik import IkSettings, WholeBodyIk  # noqa: E402
from wb_ik.motions import LPG_MOTIONS, MOTIONS  # noqa: E402
from wb_ik.reference import quasi_static_reference  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
DT = 0.005
WARM_UP_STEPS = 5
TARGET_STEP_S = 0.5e-3


def lpg_plans(robot_name: str) -> tuple[list[tuple[str, object, object]], list[str]]:
    """(scenario, sequence, trajectory) of every scenario of the robot, planned
    offline over the whole sequence by the LPG's OCP, and the scenarios whose
    OCP did not converge."""
    from centroidal_lpg.ocp import CentroidalOcp, OcpSettings

    robot = load_robot(robot_name)
    # point forces (the records' control): Solo-12's point contacts have no 6D CWC for the wrench control
    settings = OcpSettings.from_yaml(control="forces")
    sequences = [(path.stem, load_scenario(path.stem).sequence)
                 for path in sorted((CONFIG_DIR / "scenarios").glob("*.yaml"))]
    sequences += [(name, make()) for name, make in LPG_MOTIONS.get(robot_name, {}).items()]
    plans, failed = [], []
    for name, sequence in sequences:
        if sequence.robot != robot_name:
            continue
        # The OCP's default window: the whole sequence and 0.2 s at rest.
        intervals = max(4, int(round((sequence.duration + 0.2) * settings.intervals_per_second)))
        solution = CentroidalOcp(robot, settings, intervals).solve(sequence)
        if solution.converged:
            plans.append((f"{name}_lpg", sequence, solution.trajectory))
        else:
            failed.append(f"{name}: {solution.status}")
    return plans, failed


def track_timed(ik: WholeBodyIk, sequence, trajectory) -> tuple[object, np.ndarray, np.ndarray]:
    """``ik.track`` with each step timed; returns the result, wall and CPU step times [s]."""
    wall, cpu = [], []
    step = ik.step

    def timed(*args, **kwargs):
        started_wall, started_cpu = time.perf_counter(), time.thread_time()
        result = step(*args, **kwargs)
        cpu.append(time.thread_time() - started_cpu)
        wall.append(time.perf_counter() - started_wall)
        return result

    ik.step = timed
    try:
        result = ik.track(sequence, trajectory, DT)
    finally:
        del ik.step
    return result, np.array(wall[WARM_UP_STEPS:]), np.array(cpu[WARM_UP_STEPS:])


def plot(path: Path, robot, result, trajectory, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pinocchio as pin

    reference = np.array([trajectory.state_at(t).com for t in result.times])
    data = robot.model.createData()
    feet = {name: [] for name, e in robot.config.effectors.items() if e.kind == "planar"}
    for q in result.q:
        pin.framesForwardKinematics(robot.model, data, q)
        for name in feet:
            feet[name].append(data.oMf[robot.frame_ids[name]].translation.copy())
    figure, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    for k, label in enumerate("xy"):
        axes[0].plot(result.times, reference[:, k], "k--", lw=1)
        axes[0].plot(result.times, result.com[:, k], label=f"CoM {label} (IK)")
    axes[0].set_ylabel("CoM [m]")
    axes[0].legend(loc="best", fontsize=8)
    axes[1].semilogy(result.times, np.linalg.norm(result.com - reference, axis=1) * 1e3 + 1e-6)
    axes[1].set_ylabel("CoM error [mm]")
    for name, positions in feet.items():
        axes[2].plot(result.times, np.array(positions)[:, 2], label=name)
    axes[2].set_ylabel("sole height [m]")
    axes[2].set_xlabel("time [s]")
    axes[2].legend(loc="best", fontsize=8)
    figure.suptitle(title)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="first motion of each robot only")
    args = parser.parse_args()
    settings = IkSettings.from_yaml()
    output = {"dt_s": DT, "target_step_s": TARGET_STEP_S, "python": platform.python_version(),
              "machine": platform.machine(), "load_average_1min": os.getloadavg()[0], "robots": {}}
    first_plot, plotted_lpg = None, False
    for robot_name, motions in MOTIONS.items():
        robot = load_robot(robot_name)
        jobs = [(name, make(), None) for name, make in motions.items()]
        if args.quick:
            jobs = jobs[:1]
        else:
            plans, failed = lpg_plans(robot_name)
            jobs += plans
            output.setdefault("lpg_not_converged", []).extend(failed)
        walls, cpus, rows = [], [], []
        for name, sequence, trajectory in tqdm(jobs, desc=robot_name, unit="motion"):
            if trajectory is None:
                trajectory = quasi_static_reference(robot, sequence)
            started = time.perf_counter()
            result, wall, cpu = track_timed(WholeBodyIk(robot, settings), sequence, trajectory)
            elapsed = time.perf_counter() - started
            walls.append(wall)
            cpus.append(cpu)
            report = result.report
            rows.append({"scenario": name, "reference": "lpg" if name.endswith("_lpg") else "quasi_static",
                         "duration_s": float(result.times[-1] - result.times[0]), "steps": len(result.times),
                         "track_wall_s": elapsed, "com_rms_m": report.com_rms_m, "com_max_m": report.com_max_m,
                         "contact_drift_m": report.contact_drift_m, "touchdown_error_m": report.touchdown_error_m,
                         "limit_violations": report.limit_violations,
                         "joint_limit_margin_min_rad": report.joint_limit_margin_min,
                         "torque_ratio_max": report.torque_ratio_max, "qp_failures": report.qp_failures,
                         "success": report.success, "message": report.message})
            # Plot the first TALOS motion, or its first LPG plan when there is one.
            if robot_name == "talos" and (first_plot is None or (name.endswith("_lpg") and not plotted_lpg)):
                plotted_lpg = name.endswith("_lpg")
                first_plot = (robot, result, trajectory, f"TALOS {name}: IK (solid) vs reference (dashed)")
        wall, cpu = np.concatenate(walls), np.concatenate(cpus)
        output["robots"][robot_name] = {
            "nv": robot.model.nv, "steps_timed": len(wall),
            "step_median_s": float(np.median(wall)), "step_p99_s": float(np.percentile(wall, 99)),
            "step_cpu_median_s": float(np.median(cpu)), "step_cpu_p99_s": float(np.percentile(cpu, 99)),
            "tracking": rows}
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "ik.json").write_text(json.dumps(output, indent=2) + "\n")
    if first_plot is not None:
        plot(RESULTS / "ik.png", *first_plot)

    print(f"IK step (dt = {DT * 1e3:.0f} ms, load average {output['load_average_1min']:.1f}):")
    print(f"{'robot':8s} {'nv':>3s} {'median':>9s} {'p99':>9s} {'cpu med':>9s} {'cpu p99':>9s}  target")
    for name, entry in output["robots"].items():
        print(f"{name:8s} {entry['nv']:3d} {entry['step_median_s'] * 1e3:7.3f}ms {entry['step_p99_s'] * 1e3:7.3f}ms "
              f"{entry['step_cpu_median_s'] * 1e3:7.3f}ms {entry['step_cpu_p99_s'] * 1e3:7.3f}ms  "
              f"{'ok' if entry['step_median_s'] <= TARGET_STEP_S else 'MISSED'} (<= {TARGET_STEP_S * 1e3:.1f} ms)")
    print(f"\n{'robot':8s} {'motion':26s} {'CoM rms':>9s} {'CoM max':>9s} {'drift':>9s} {'viol':>5s} "
          f"{'tau/lim':>7s}  feasible")
    for name, entry in output["robots"].items():
        for row in entry["tracking"]:
            print(f"{name:8s} {row['scenario']:26s} {row['com_rms_m'] * 1e3:7.3f}mm {row['com_max_m'] * 1e3:7.3f}mm "
                  f"{row['contact_drift_m'] * 1e3:7.4f}mm {row['limit_violations']:5d} {row['torque_ratio_max']:7.2f}  "
                  f"{row['success']}")
    print(f"\nwrote {RESULTS / 'ik.json'}" + (f" and {RESULTS / 'ik.png'}" if first_plot else ""))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
