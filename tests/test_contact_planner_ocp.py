"""Planned plans through the centroidal OCP (issue 22): the planner's stairs and debris are solved."""

from __future__ import annotations

import numpy as np
import pytest

from centroidal_lpg.experiments.debris import DebrisTiming
from centroidal_lpg.experiments.debris_run import DebrisConfig, DebrisWorker
from centroidal_lpg.ocp import CentroidalOcp, OcpSettings
from centroidal_lpg.robot import load_robot_config
from contact_planner import PlannerSettings, RobotReach, SurfacePlanner, Timing
from centroidal_lpg.experiments.debris_terrain import debris_terrain
from contact_planner.scenarios import standing_start, stairs_goal, stairs_terrain

EXP2_TIMING = Timing(initial=2.0, swing=1.4, support=0.2, final=3.0)
"""config/scenarios/exp2_stairs.yaml's phase durations [s]."""


@pytest.fixture(scope="module")
def reach():
    return RobotReach.load("talos")


@pytest.mark.slow
@pytest.mark.parametrize("rise", [0.10, 0.15])
def test_the_ocp_solves_planned_stairs(robot, reach, rise):
    planner = SurfacePlanner(load_robot_config("talos"), reach, PlannerSettings(timing=EXP2_TIMING))
    sequence = planner.plan(stairs_terrain(rise=rise), standing_start(), stairs_goal()).to_sequence()
    intervals = max(int(round(10.0 * (sequence.duration + 0.2))), 2 * len(sequence.phases) + 2)
    ocp = CentroidalOcp(robot, OcpSettings(control="wrench"), intervals, effectors=("left_sole", "right_sole"))
    solution = ocp.solve(sequence)
    assert solution.converged, solution.status
    feet = np.array([p.position_world for p in sequence.phases[-1].contacts])
    final = solution.trajectory.com[-1]
    assert np.linalg.norm(final[:2] - feet[:, :2].mean(axis=0)) < 0.05  # at rest over the final stance
    assert 0.6 < final[2] - feet[:, 2].max() < 1.0
    assert np.all(np.diff(solution.trajectory.com[:, 2]) > -0.02)  # up the stairs, no dive


@pytest.mark.slow
@pytest.mark.parametrize("set_name, seed", [("simple", 3), ("difficult", 3)])
def test_the_table2_ocp_and_ik_run_a_planned_debris_crossing(reach, set_name, seed):
    """The OCP solves the planned crossing; the IK tracks it whenever it tracks the generator's
    footholds of the same field (the planner is judged against the generator, not the IK)."""
    timing = DebrisTiming()
    planner = SurfacePlanner(load_robot_config("talos"), reach,
                             PlannerSettings(timing=Timing(timing.initial, timing.swing, timing.support, timing.final)))
    terrain, goal, _ = debris_terrain(set_name, seed)  # the stones only
    sequence = planner.plan(terrain, standing_start(), goal).to_sequence()
    worker = DebrisWorker(DebrisConfig())
    solution, fields = worker.solve("CWC", sequence)
    assert fields["ocp_success"], fields
    tracked = worker.track(sequence, solution.trajectory)
    if not tracked["ik_success"]:
        generated = worker.sequence(set_name, seed)
        baseline, baseline_fields = worker.solve("CWC", generated)
        assert baseline_fields["ocp_success"], baseline_fields
        assert not worker.track(generated, baseline.trajectory)["ik_success"], tracked
