"""Plans executed in MuJoCo: the first two steps of flat_walk at the
scenario's timing, planned by the centroidal OCP, are tracked within 5 cm
with no foot slipping 2 cm; a push in single support is recovered with
feedback on the measured centroidal state while the open-loop replay of the
same motion falls or drifts further."""

from __future__ import annotations

import numpy as np
import pytest

from centroidal_lpg.ocp import OcpSettings
from centroidal_lpg.robot import load_robot
from wb_ik.sim import Push
from wb_ik.sim.closed_loop import Experiment, retimed_scenario, survived
from wb_ik.sim.replan import offline_plan

pytestmark = pytest.mark.slow

PUSH_IMPULSE = 25.0
"""Forward impulse [N s] of the push test, 0.1 s long (bench_closed_loop.py:
the closed loop survives 30 N s forward, the open-loop replay 22.5)."""


@pytest.fixture(scope="module")
def experiment():
    robot = load_robot("talos")
    sequence = retimed_scenario("flat_walk", 0.25, 2)  # the scenario's own timing, 2 steps
    # The wrench control, as the pipeline (see bench_closed_loop.py).
    return Experiment(robot, sequence, offline_plan(robot, sequence, OcpSettings.from_yaml(control="wrench")))


def test_short_walk_tracks_the_ocp_plan(experiment):
    log, result = experiment.nominal, experiment.evaluate(experiment.nominal)
    assert survived(result)
    assert result.max_com_error < 0.05
    assert result.max_foot_slip < 0.02
    assert result.max_placement_error < 0.02
    assert result.physics_rate >= 500
    # The robot really walked: both feet ended on their last placements.
    for effector in ("left_sole", "right_sole"):
        final = experiment.sequence.phases[-1].contact(effector).position_world
        np.testing.assert_allclose(log.effector_positions[effector][-1][:2], final[:2], atol=0.02)


def test_push_in_single_support_closed_vs_open_loop(experiment):
    # The open-loop replay walks unpushed: the push, not the replay, tells them apart.
    assert survived(experiment.open_loop()[1])
    single_support_start = float(experiment.sequence.start_times[1])
    push = Push(np.array([PUSH_IMPULSE / 0.1, 0.0, 0.0]), single_support_start + 0.3, 0.1)
    _, closed = experiment.closed_loop((push,))
    _, open_ = experiment.open_loop((push,))
    assert survived(closed)
    assert closed.max_foot_slip < 0.02
    assert (not survived(open_)) or open_.max_com_error > 2 * closed.max_com_error
