"""Plans executed in MuJoCo: a short walk tracks its plan, and a push in
single support is recovered with feedback on the measured centroidal state
while the open-loop replay of the same motion falls or drifts further."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from centroidal_lpg.robot import load_robot
from centroidal_lpg.scenario import scenario_from_dict, scenario_path
from wb_ik.sim import ControllerSettings, Push, Simulator, TrackingController
from wb_ik.sim.closed_loop import metrics, run
from wb_ik.reference import quasi_static_reference
from wb_ik.sim.reference import PlanReference, initial_configuration

pytestmark = pytest.mark.slow


def flat_walk_steps(count: int):
    """The first ``count`` steps of flat_walk, with 1 s double supports (the
    quasi-static stand-in plan, wb_ik's, needs slow weight transfers)."""
    data = yaml.safe_load(scenario_path("flat_walk").read_text())
    data.update(initial_duration=1.0, support_duration=1.0, final_duration=1.0, steps=data["steps"][:count])
    return scenario_from_dict(data).sequence


def setup(robot, sequence, settings):
    simulator = Simulator(robot)
    q0 = initial_configuration(robot, sequence)
    simulator.reset(q0)
    trajectory = quasi_static_reference(robot, sequence)
    controller = TrackingController(robot, simulator.mj.effort_limit, simulator.mj.joint_damping,
                                    simulator.settings.armature, settings)
    return simulator, controller, trajectory, q0


def test_short_walk_tracks_the_plan():
    robot = load_robot("talos")
    sequence = flat_walk_steps(2)
    simulator, controller, trajectory, q0 = setup(robot, sequence, ControllerSettings.task_space())
    log = run(simulator, controller, PlanReference(robot, sequence, trajectory, posture=q0), sequence.duration)
    result = metrics(log, sequence, sequence.duration, simulator.timestep)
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
    single_support_start = sequence.start_times[1]
    push = Push(np.array([0.0, 200.0, 0.0]), single_support_start + 0.3, 0.1)  # 20 N s, lateral

    simulator, closed, trajectory, q0 = setup(robot, sequence, ControllerSettings.task_space())
    nominal = run(simulator, closed, PlanReference(robot, sequence, trajectory, posture=q0), sequence.duration)
    assert metrics(nominal, sequence, sequence.duration, simulator.timestep).completed

    simulator.reset(q0)
    closed_log = run(simulator, closed, PlanReference(robot, sequence, trajectory, posture=q0),
                     sequence.duration, pushes=(push,))
    closed_result = metrics(closed_log, sequence, sequence.duration, simulator.timestep)

    # Open loop: replay the unpushed run's whole-body motion and forces,
    # without feedback on the measured centroidal state.
    open_controller = TrackingController(robot, simulator.mj.effort_limit, simulator.mj.joint_damping,
                                         simulator.settings.armature, ControllerSettings.joint_space())
    simulator.reset(q0)
    open_log = run(simulator, open_controller,
                   PlanReference(robot, sequence, trajectory, joints=nominal.joint_trajectory()),
                   sequence.duration, pushes=(push,))
    open_result = metrics(open_log, sequence, sequence.duration, simulator.timestep)

    assert closed_result.completed
    assert closed_result.final_com_error < 0.02
    assert closed_result.max_foot_slip < 0.02
    assert (not open_result.completed) or open_result.max_com_error > 2 * closed_result.max_com_error
