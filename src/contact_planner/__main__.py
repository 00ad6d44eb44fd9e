"""Plan a terrain file into a scenario file:

    python -m contact_planner config/terrains/exp2_stairs.yaml [-o planned.yaml] [--reach-mass 0.9]

The terrain file holds ``surfaces`` (``[{vertices: [[x, y, z], ...], friction,
effectors, name}]``, world frame [m]), ``goal: {xy: [x, y], yaw}`` [m, rad],
optionally ``robot``, ``start`` (``{effector: {xyz, rpy}}`` [m, rad], as in scenarios;
default: the standing start) and the four ``*_duration`` [s]. The output is a
scenario in the compact form (``config/scenarios/*.yaml``), which
``python -m centroidal_lpg.run --scenario planned.yaml`` runs. Exit 1 with the
reason on a refused terrain or no plan.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import yaml

from centroidal_lpg.contacts import ContactPatch, rotation_from_rpy
from centroidal_lpg.robot import load_robot_config

from . import PlannerSettings, PlanningError, RobotReach, SurfacePlanner, TerrainError, Timing, make_terrain
from .scenarios import standing_start


def main(argv: list[str] | None = None) -> int:
    """Read the terrain file, plan, write (or print) the scenario; the exit code."""
    parser = argparse.ArgumentParser(prog="python -m contact_planner", description=__doc__.splitlines()[0])
    parser.add_argument("terrain", type=Path, help="terrain YAML (surfaces, goal)")
    parser.add_argument("-o", "--output", type=Path, help="scenario YAML to write (default: print it)")
    parser.add_argument("--reach-mass", type=float, default=0.9, help="proxy mass the reach bounds [-]")
    args = parser.parse_args(argv)
    data = yaml.safe_load(args.terrain.read_text())
    robot = load_robot_config(str(data.get("robot", "talos")))
    defaults = Timing()
    timing = Timing(*(float(data.get(f"{name}_duration", getattr(defaults, name)))
                      for name in ("initial", "swing", "support", "final")))
    start = [ContactPatch(name, np.asarray(place["xyz"], float), rotation_from_rpy(*place.get("rpy", (0, 0, 0))))
             for name, place in data["start"].items()] if "start" in data else standing_start(robot.name)
    try:
        terrain = make_terrain(data.get("surfaces") or [], tuple(robot.effectors))
        reach = RobotReach.load(robot.name, mass=args.reach_mass)
        planner = SurfacePlanner(robot, reach, PlannerSettings(timing=timing))
        plan = planner.plan(terrain, start, data["goal"]["xy"], data["goal"].get("yaw"))
    except (TerrainError, PlanningError) as error:
        print(f"{args.terrain}: {error}", file=sys.stderr)
        return 1
    scenario = plan.to_scenario_dict(args.output.stem if args.output else args.terrain.stem)
    scenario["description"] = f"planned by contact_planner from {args.terrain.name}"
    text = yaml.safe_dump(scenario, sort_keys=False, default_flow_style=None)
    print(f"{len(plan.steps)} steps planned in {plan.solve_s * 1e3:.0f} ms", file=sys.stderr)
    if args.output:
        args.output.write_text(text)
    else:
        print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
