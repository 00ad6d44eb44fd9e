"""Plans executed in MuJoCo: a short walk tracks its plan, and a push in
single support is recovered with feedback on the measured centroidal state
while the open-loop replay of the same motion falls or drifts further."""

from __future__ import annotations

import numpy as np
import pytest

from centroidal_lpg.robot import load_robot
from wb_ik.reference import quasi_static_reference
from wb_ik.sim import Push
from wb_ik.sim.closed_loop import Experiment, metrics, retimed_scenario, survived

pytestmark = pytest.mark.slow


def flat_walk_steps(count: int):
    """The first ``count`` steps of flat_walk, with 1 s double supports (the
    quasi-static stand-in plan, wb_ik's, needs slow weight transfers)."""
    return retimed_scenario("flat_walk", 1.0, count)


def test_short_walk_tracks_the_plan():
    robot = load_robot("talos")
    sequence = flat_walk_steps(2)
    experiment = Experiment(robot, sequence, quasi_static_reference(robot, sequence))
    log, result = experiment.closed_loop()
    assert result.completed
    assert result.max_com_error < 0.05
    assert result.max_foot_slip < 0.02
    assert result.max_placement_error < 0.02
    assert result.physics_rate >= 500
    # The robot really walked: the right foot ended on its second placement.
    final = sequence.phases[-1].contact("right_sole").position_world
    np.testing.assert_allclose(log.effector_positions["right_sole"][-1][:2], final[:2], atol=0.02)


def test_push_in_single_support_closed_vs_open_loop():
    robot = load_robot("talos")
    sequence = flat_walk_steps(1)
    experiment = Experiment(robot, sequence, quasi_static_reference(robot, sequence))
    assert survived(metrics(experiment.nominal, sequence, sequence.duration, experiment.simulator.timestep))
    push = Push(np.array([0.0, 200.0, 0.0]), sequence.start_times[1] + 0.3, 0.1)  # 20 N s, lateral
    _, closed = experiment.closed_loop((push,))
    _, open_ = experiment.open_loop((push,))
    assert survived(closed)
    assert closed.final_com_error < 0.02
    assert closed.max_foot_slip < 0.02
    assert (not open_.completed) or open_.max_com_error > 2 * closed.max_com_error
