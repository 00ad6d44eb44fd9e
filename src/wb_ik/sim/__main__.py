"""Run a scenario in MuJoCo, without ROS.

    python -m wb_ik.sim [--scenario flat_walk] [--plan ocp|quasi_static]
                        [--control wrench|forces] [--support-duration S]
                        [--steps N] [--loop closed|open] [--replan]
                        [--push FX,FY,FZ@T] [--plot out.png]

The centroidal plan is the OCP's over the whole sequence (default; about
half a minute to build and solve), with the wrench control of the quadratic
CWC (default, as ``centroidal_lpg.run``) or point forces, or wb_ik's
quasi-static reference, which needs slow double supports
(``--support-duration``, default 1 s for it). The MuJoCo world holds the
scenario's terrain boxes.
``--replan`` adds the centroidal OCP in receding horizon from the measured
state every 0.1 s (slow: one solve per tick). Prints the run's metrics;
``--plot`` saves the CoM and feet. Exit code 0 when the robot survived.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from centroidal_lpg.ocp import OcpSettings
from centroidal_lpg.robot import load_robot
from centroidal_lpg.scenario import load_scenario

from ..reference import quasi_static_reference
from .closed_loop import Experiment, RunLog, retimed_scenario, survived
from .model import SimSettings, link_effectors
from .replan import ReplannerFactory, offline_plan
from .simulator import Push, Simulator


def parse_push(text: str, duration: float) -> Push:
    """``FX,FY,FZ@T`` -> a push of that force [N] from T [s] for ``duration`` [s]."""
    force, _, start = text.partition("@")
    values = np.array([float(v) for v in force.split(",")])
    if values.shape != (3,) or not start:
        raise argparse.ArgumentTypeError(f"push '{text}' is not FX,FY,FZ@T")
    return Push(values, float(start), duration)


def save_plot(log: RunLog, path: str, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, (top, side) = plt.subplots(1, 2, figsize=(11, 4))
    com, plan = np.array(log.com), np.array(log.com_original)
    top.plot(plan[:, 0], plan[:, 1], "k--", label="planned CoM")
    top.plot(com[:, 0], com[:, 1], label="measured CoM")
    for name, positions in log.effector_positions.items():
        p = np.array(positions)
        top.plot(p[:, 0], p[:, 1], ":", label=name)
    top.set_xlabel("x [m]")
    top.set_ylabel("y [m]")
    top.axis("equal")
    top.legend(fontsize=8)
    side.plot(log.times, plan[:, 1], "k--", label="planned CoM y")
    side.plot(log.times, np.array(log.com_planned)[:, 1], "k:", label="tracked CoM y (re-planned)")
    side.plot(log.times, com[:, 1], label="measured CoM y")
    side.plot(log.times, com[:, 0] - plan[:, 0], label="CoM x error")
    side.set_xlabel("time [s]")
    side.set_ylabel("[m]")
    side.legend(fontsize=8)
    figure.suptitle(title)
    figure.tight_layout()
    figure.savefig(path, dpi=120)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="flat_walk")
    parser.add_argument("--plan", choices=("ocp", "quasi_static"), default="ocp")
    parser.add_argument("--control", choices=("wrench", "forces"),
                        help="OCP control (default: config/ocp.yaml's): the quadratic CWC wrench, or point forces "
                             "(their optimum keeps the centre of pressure within ~5 mm of a sole corner in single "
                             "support)")
    parser.add_argument("--support-duration", type=float, default=None,
                        help="double supports [s] (default: the scenario's; 1 s with --plan quasi_static)")
    parser.add_argument("--steps", type=int, default=None, help="only the first N steps")
    parser.add_argument("--loop", choices=("closed", "open"), default="closed")
    parser.add_argument("--replan", action="store_true", help="closed loop re-plans with the OCP")
    parser.add_argument("--push", action="append", default=[], help="FX,FY,FZ@T (world, N, s)")
    parser.add_argument("--push-duration", type=float, default=0.1)
    parser.add_argument("--plot", default="", help="PNG of the CoM and feet")
    args = parser.parse_args(argv)

    support = args.support_duration
    if support is None and args.plan == "quasi_static":
        support = 1.0
    scenario = load_scenario(args.scenario)
    if support is None:
        sequence = scenario.sequence
        if args.steps is not None:
            raise SystemExit("--steps needs --support-duration (a retimed footstep scenario)")
    else:
        sequence = retimed_scenario(args.scenario, support, args.steps)
    robot = load_robot(sequence.robot)
    ocp_settings = OcpSettings.from_yaml() if args.control is None else OcpSettings.from_yaml(control=args.control)
    if args.plan == "ocp":
        print(f"solving the centroidal OCP ({ocp_settings.control}) over {sequence.duration:.2f} s ...", flush=True)
        trajectory = offline_plan(robot, sequence, ocp_settings)
    else:
        trajectory = quasi_static_reference(robot, sequence)
    factory = None
    if args.replan:
        factory = ReplannerFactory(robot, sequence, settings=ocp_settings)
    simulator = Simulator(robot, SimSettings(terrain=scenario.terrain,
                                             contact_effectors=link_effectors(robot, sequence.effectors)))
    experiment = Experiment(robot, sequence, trajectory, simulator=simulator, replanner_factory=factory)
    pushes = tuple(parse_push(p, args.push_duration) for p in args.push)
    log, result = experiment.closed_loop(pushes) if args.loop == "closed" else experiment.open_loop(pushes)
    replans = ""
    if args.replan:
        replans = (f", {log.replans} re-plans ({factory.failures} failed, median solve "
                   f"{1e3 * np.median(factory.solve_times):.0f} ms)")
    print(f"{args.scenario}: {len(sequence.phases)} phases, {sequence.duration:.2f} s "
          f"+ {experiment.duration - sequence.duration:.1f} s settling, {args.loop} loop{replans}")
    print(f"  survived: {survived(result)} (fell: {log.fell}"
          + (f" at {log.fall_time:.2f} s" if log.fell else "") + ")")
    print(f"  CoM error max {100 * result.max_com_error:.1f} cm, final {100 * result.final_com_error:.1f} cm; "
          f"foot slip max {1000 * result.max_foot_slip:.1f} mm; touch-down error max "
          f"{1000 * result.max_placement_error:.1f} mm")
    print(f"  physics {result.physics_rate:.0f} Hz, real-time factor {result.realtime_factor:.2f} wall, "
          f"{result.realtime_factor_cpu:.2f} CPU")
    if args.plot:
        save_plot(log, args.plot, f"{robot.config.name} {args.scenario} ({args.plan} plan), {args.loop} loop")
        print(f"  plot: {args.plot}")
    return 0 if survived(result) else 1


if __name__ == "__main__":
    sys.exit(main())
