"""A scene bag without ROS and without the LPG: the whole-body IK tracking
the quasi-static CoM reference of a scenario (wb_ik), written with rosbags.

    python -m centroidal_lpg.viz.ik_bag --scenario flat_walk --out bags/flat_walk_ik

Same topics as a pipeline run records from the viz node (``/robot_description``,
``/tf``, ``/tf_static``, ``markers/*``, ``/joint_states``, ``/ik/base_pose``), so
Foxglove, ``centroidal_lpg.view`` and ``centroidal_lpg.viz.render`` read it
alike. The CoM reference is wb_ik's minimum-jerk quasi-static stand-in, not
the centroidal OCP: use it to look at a scenario before the LPG runs it.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from ..robot import load_robot
from ..scenario import load_scenario
from .bag import write_motion_bag


def ik_motion(scenario: str, dt: float = 0.01):
    """(robot, scenario, times [s] (N,), q (N, nq), reference) of the IK on a
    scenario's quasi-static reference.

    Raises:
        ImportError: wb_ik is not installed.
    """
    from wb_ik import WholeBodyIk
    from wb_ik.reference import quasi_static_reference

    loaded = load_scenario(scenario)
    robot = load_robot(loaded.sequence.robot)
    reference = quasi_static_reference(robot, loaded.sequence, dt=dt)
    result = WholeBodyIk(robot).track(loaded.sequence, reference, dt=dt)
    return robot, loaded, np.asarray(result.times), np.asarray(result.q), reference


def main(argv: list[str] | None = None) -> int:
    """Command line (see the module docstring)."""
    parser = argparse.ArgumentParser(description="Write a scene bag of the IK on a scenario (no ROS, no LPG).")
    parser.add_argument("--scenario", default="flat_walk")
    parser.add_argument("--out", type=Path, default=None, help="bag folder (default bags/<scenario>_ik)")
    parser.add_argument("--dt", type=float, default=0.01, help="IK step and TF period [s]")
    args = parser.parse_args(argv)
    out = args.out or Path("bags") / f"{Path(args.scenario).stem}_ik"
    if out.exists():
        print(f"ik_bag: {out} exists", file=sys.stderr)
        return 2
    robot, scenario, times, q, reference = ik_motion(args.scenario, args.dt)
    write_motion_bag(out, robot, scenario.sequence, times, q, reference, scenario.terrain)
    print(f"ik_bag: wrote {out} ({len(times)} frames, {times[-1] - times[0]:.2f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
