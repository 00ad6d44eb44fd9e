"""Plans a robot can follow (docs/ocp.md): the friction margin, the
angular-momentum bound and the centred final rest, each measured on solved
plans with the tests' own code (the plan's normals and mu, Pinocchio's
inertia, the final feet's positions), not with the OCP's."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from centroidal_lpg.dynamics import G0
from centroidal_lpg.exceptions import ConfigError
from centroidal_lpg.ocp import CentroidalOcp, OcpSettings
from centroidal_lpg.scenario import load_scenario

SOLVER_SLACK = 1e-3
"""What the solver's KKT tolerance (1e-4) and the cone smoothing leave over a bound [-]."""


def intervals_for(sequence) -> int:
    """10 intervals per second over the sequence and its 0.2 s at rest, >= 2 per phase."""
    return max(int(round(10 * (sequence.duration + 0.2))), 2 * len(sequence.phases) + 2)


def max_friction_ratio(trajectory, sequence, weight: float) -> float:
    """max |f_t| / (mu f_n) over the knots' loaded contact points, mu the plan's [-]."""
    worst = 0.0
    for k, phase_index in enumerate(trajectory.knot_phases):
        for patch in sequence.phases[int(phase_index)].contacts:
            normal = np.asarray(patch.rotation_world)[:, 2]
            for force in trajectory.contact_forces[patch.effector][k]:
                pushing = float(force @ normal)
                if pushing > 1e-3 * weight:  # a ratio of vanishing forces means nothing
                    sliding = np.linalg.norm(force - pushing * normal)
                    worst = max(worst, sliding / (patch.friction_coefficient * pushing))
    return worst


@pytest.fixture(scope="module")
def handrail():
    return load_scenario("exp3_handrail").sequence


@pytest.fixture(scope="module")
def handrail_plan(robot, handrail):
    """The handrail climb (wrench, the shipped settings but a 0.2 margin)."""
    ocp = CentroidalOcp(robot, OcpSettings(friction_margin=0.2), intervals_for(handrail),
                        effectors=handrail.effectors)
    solution = ocp.solve(handrail)
    assert solution.converged, solution.status
    return solution.trajectory


@pytest.fixture(scope="module")
def walk_plan(robot, sequence):
    """The flat walk with the shipped settings."""
    solution = CentroidalOcp(robot, OcpSettings(), intervals_for(sequence)).solve(sequence)
    assert solution.converged, solution.status
    return solution.trajectory


def test_plan_settings_are_validated():
    assert OcpSettings(friction_margin=0.25).effective_friction(0.8) == pytest.approx(0.6)
    for bad in (-0.1, 1.0, float("nan"), "0.1", True):
        with pytest.raises(ConfigError, match="friction_margin"):
            OcpSettings(friction_margin=bad)
    assert OcpSettings(max_body_rate=None).max_body_rate is None
    for bad in (0.0, -1.0, float("inf"), "0.3", True):
        with pytest.raises(ConfigError, match="max_body_rate"):
            OcpSettings(max_body_rate=bad)
    with pytest.raises(ConfigError, match="rest_centred"):
        OcpSettings(rest_centred=1)


@pytest.mark.parametrize("control", ["wrench", "forces"])
def test_walk_forces_keep_the_friction_margin(robot, sequence, control):
    """Each cone the OCP builds uses (1 - margin) mu: the published point
    forces (the wrench's exact-cone distribution, or the point forces) use at
    most 1 - margin of the plan's friction."""
    margin = 0.2
    ocp = CentroidalOcp(robot, OcpSettings(control=control, friction_margin=margin), intervals_for(sequence),
                        effectors=sequence.effectors)
    solution = ocp.solve(sequence)
    assert solution.converged, solution.status
    assert max_friction_ratio(solution.trajectory, sequence, robot.mass * G0) <= 1 - margin + SOLVER_SLACK


@pytest.mark.slow  # its plan takes 15 s of make test-quick at load 6 (2026-12-18)
def test_handrail_forces_keep_the_friction_margin(robot, handrail, handrail_plan):
    """Feet and the gripper on the rail (mu 0.7) included."""
    assert max_friction_ratio(handrail_plan, handrail, robot.mass * G0) <= 1 - 0.2 + SOLVER_SLACK


@pytest.mark.slow  # its plan (the module's handrail fixture) takes 37 s of make test-quick at load 6
def test_handrail_angular_momentum_stays_within_the_robots_bound(robot, handrail_plan):
    """||L|| <= lambda_max(I_G) omega_max, I_G the composite inertia at the
    reference posture; the climb carried up to 50-94 kg m^2/s without it."""
    data = robot.model.createData()
    pin.ccrba(robot.model, data, robot.q_reference, np.zeros(robot.model.nv))
    bound = np.max(np.linalg.eigvalsh(data.Ig.inertia)) * OcpSettings().max_body_rate
    assert 4.0 < bound < 6.0  # TALOS: 16.3 kg m^2 at 0.3 rad/s
    norms = np.linalg.norm(handrail_plan.angular_momentum, axis=1)
    assert norms.max() <= bound * (1 + SOLVER_SLACK)


def test_the_walk_ends_at_rest_centred_over_both_feet(robot, sequence, walk_plan):
    """The final CoM is over the middle of the final feet, each carrying half
    the weight (it stopped 10 cm off, 86 % on one foot, before)."""
    final = sequence.phases[-1]
    centre = np.mean([patch.position_world for patch in final.contacts], axis=0)
    assert np.linalg.norm(walk_plan.com[-1, :2] - centre[:2]) < 0.01
    loads = {patch.effector: walk_plan.contact_forces[patch.effector][-1, :, 2].sum() for patch in final.contacts}
    assert sum(loads.values()) == pytest.approx(robot.mass * G0, rel=1e-3)
    for load in loads.values():
        assert load == pytest.approx(robot.mass * G0 / 2, rel=0.05)
    assert np.linalg.norm(walk_plan.com_velocity[-1]) < 1e-3
