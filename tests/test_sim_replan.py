"""Re-planning from a measured state with the LPG's receding horizon: the
new plan starts at the measured state and covers the horizon."""

from __future__ import annotations

import numpy as np
import pytest

from centroidal_lpg.robot import load_robot
from centroidal_lpg.trajectory import CentroidalState
from wb_ik.sim.closed_loop import retimed_scenario
from wb_ik.sim.replan import ReplannerFactory

pytestmark = pytest.mark.slow


def test_replan_starts_at_the_measured_state():
    robot = load_robot("talos")
    sequence = retimed_scenario("flat_walk", 0.25, steps=1)
    factory = ReplannerFactory(robot, sequence, horizon=1.0)
    replanner = factory()
    rng = np.random.default_rng(5)
    for time in (0.3, 0.9):  # double support, then single support on the left foot
        stance = np.mean([c.position_world for c in sequence.phase_at(time).contacts], axis=0)
        com = stance + np.array([0.0, 0.0, 0.87]) + rng.normal(scale=0.01, size=3)
        velocity = np.array([0.05, 0.15, 0.0])  # as after a lateral push
        momentum = rng.normal(scale=0.5, size=3)
        measured = CentroidalState(time, com, velocity, np.zeros(3), momentum, np.zeros(3))
        plan = replanner.replan(time, measured)
        assert plan is not None and plan.is_finite()
        assert plan.times[0] == pytest.approx(time) and plan.times[-1] == pytest.approx(time + 1.0)
        np.testing.assert_allclose(plan.com[0], com, atol=1e-6)
        np.testing.assert_allclose(plan.com_velocity[0], velocity, atol=1e-6)
        np.testing.assert_allclose(plan.angular_momentum[0], momentum, atol=1e-5)
    assert replanner.replan(sequence.duration, measured) is None  # nothing left to plan
    assert factory.failures == 0 and len(factory.solve_times) == 2
