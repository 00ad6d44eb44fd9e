"""Whole-body feasibility of a plan from the command line.

    python -m wb_ik --scenario flat_walk                      # the LPG's OCP plan
    python -m wb_ik --scenario flat_walk --reference quasi_static
    python -m wb_ik --motion stairs_15cm_quasi_static --robot talos --plot ik.png

Plans the scenario (``config/scenarios/<name>.yaml`` or a YAML path) with the
centroidal OCP over the whole sequence, or takes the quasi-static reference,
tracks it with the whole-body IK and prints the feasibility report. Exit
code 0 when the plan is feasible, 1 when not, 2 on bad input.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from centroidal_lpg.exceptions import LpgError
from centroidal_lpg.robot import load_robot
from centroidal_lpg.scenario import load_scenario

from .exceptions import IkError
from .ik import WholeBodyIk
from .motions import LPG_MOTIONS, MOTIONS
from .reference import quasi_static_reference
from .settings import IkSettings


def main(argv: list[str] | None = None) -> int:
    """Run the command; returns the exit code."""
    parser = argparse.ArgumentParser(prog="python -m wb_ik", description=__doc__.splitlines()[0])
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--scenario", help="scenario name or YAML path")
    source.add_argument("--motion", help="a sequence of wb_ik.motions (with --robot)")
    parser.add_argument("--robot", default="talos", help="robot of --motion [talos]")
    parser.add_argument("--reference", choices=("lpg", "quasi_static"), default=None,
                        help="centroidal plan: the LPG's OCP or the quasi-static reference "
                             "[lpg for scenarios and LPG motions, quasi_static for the others]")
    parser.add_argument("--dt", type=float, default=0.005, help="control period [s] [0.005]")
    parser.add_argument("--config", default=None, help="IK settings YAML [config/ik.yaml]")
    parser.add_argument("--plot", default=None, help="write a PNG of the CoM and effector heights")
    args = parser.parse_args(argv)
    try:
        if args.scenario:
            sequence = load_scenario(args.scenario).sequence
            reference = args.reference or "lpg"
        else:
            motions = {**MOTIONS.get(args.robot, {}), **LPG_MOTIONS.get(args.robot, {})}
            if args.motion not in motions:
                parser.error(f"no motion '{args.motion}' for {args.robot} (known: {', '.join(sorted(motions))})")
            sequence = motions[args.motion]()
            reference = args.reference or ("lpg" if args.motion in LPG_MOTIONS.get(args.robot, {})
                                           else "quasi_static")
        robot = load_robot(sequence.robot)
        settings = IkSettings.from_yaml(args.config) if args.config else IkSettings.from_yaml()
        started = time.perf_counter()
        if reference == "lpg":
            from centroidal_lpg.ocp import CentroidalOcp, OcpSettings

            # point forces: Solo-12's point contacts have no 6D CWC for the wrench control
            ocp_settings = OcpSettings.from_yaml(control="forces")
            intervals = max(4, int(round((sequence.duration + 0.2) * ocp_settings.intervals_per_second)))
            solution = CentroidalOcp(robot, ocp_settings, intervals).solve(sequence)
            print(f"OCP: {solution.status}, {solution.iterations} iterations, "
                  f"{time.perf_counter() - started:.1f} s (build and solve)")
            if not solution.converged:
                print("warning: the OCP did not converge; tracking its last iterate")
            trajectory = solution.trajectory
        else:
            trajectory = quasi_static_reference(robot, sequence)
        started = time.perf_counter()
        result = WholeBodyIk(robot, settings).track(sequence, trajectory, args.dt, progress=True)
        elapsed = time.perf_counter() - started
    except (LpgError, IkError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    report = result.report
    print(f"IK: {len(result.times)} steps of {args.dt * 1e3:.1f} ms in {elapsed:.2f} s "
          f"(with the report)")
    for name in ("com_rms_m", "com_max_m", "contact_drift_m", "touchdown_error_m"):
        print(f"  {name:24s} {getattr(report, name) * 1e3:10.4f} mm")
    print(f"  {'joint_limit_margin_min':24s} {report.joint_limit_margin_min:10.4f} rad")
    print(f"  {'limit_violations':24s} {report.limit_violations:10d}")
    print(f"  {'torque_ratio_max':24s} {report.torque_ratio_max:10.3f}")
    print(f"  {'qp_failures':24s} {report.qp_failures:10d}")
    print(report.message if report.success else f"NOT FEASIBLE: {report.message}")
    if args.plot:
        plot(args.plot, robot, result, trajectory)
        print(f"wrote {args.plot}")
    return 0 if report.success else 1


def plot(path: str, robot, result, trajectory) -> None:
    """CoM (IK and reference) and effector heights over time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pinocchio as pin

    reference = np.array([trajectory.state_at(t).com for t in result.times])
    data = robot.model.createData()
    heights = np.zeros((len(result.times), len(robot.frame_ids)))
    for k, q in enumerate(result.q):
        pin.framesForwardKinematics(robot.model, data, q)
        heights[k] = [data.oMf[frame].translation[2] for frame in robot.frame_ids.values()]
    figure, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    for k, label in enumerate("xyz"):
        axes[0].plot(result.times, reference[:, k], "k--", lw=1)
        axes[0].plot(result.times, result.com[:, k], label=f"CoM {label}")
    axes[0].set_ylabel("CoM [m] (dashed: reference)")
    axes[0].legend(fontsize=8)
    for k, name in enumerate(robot.frame_ids):
        axes[1].plot(result.times, heights[:, k], label=name)
    axes[1].set_ylabel("effector height [m]")
    axes[1].set_xlabel("time [s]")
    axes[1].legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


if __name__ == "__main__":
    sys.exit(main())
