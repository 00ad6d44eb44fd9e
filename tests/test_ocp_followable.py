"""Plans a robot can follow (docs/ocp.md): the friction margin, measured on
solved plans with the tests' own friction ratio (the plan's normals and mu,
not the OCP's cones)."""

from __future__ import annotations

import numpy as np
import pytest

from centroidal_lpg.dynamics import G0
from centroidal_lpg.exceptions import ConfigError
from centroidal_lpg.ocp import CentroidalOcp, OcpSettings
from centroidal_lpg.scenario import load_scenario

SOLVER_SLACK = 1e-3
"""What the solver's KKT tolerance (1e-4) and the cone smoothing leave over a bound [-]."""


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


def test_friction_margin_is_a_fraction_below_one():
    assert OcpSettings(friction_margin=0.25).effective_friction(0.8) == pytest.approx(0.6)
    for bad in (-0.1, 1.0, float("nan"), "0.1", True):
        with pytest.raises(ConfigError, match="friction_margin"):
            OcpSettings(friction_margin=bad)


@pytest.mark.parametrize("control, scenario", [("wrench", "flat_walk"), ("wrench", "exp3_handrail"),
                                               ("forces", "flat_walk")])
def test_planned_forces_keep_the_friction_margin(robot, control, scenario):
    """Each cone the OCP builds uses (1 - margin) mu: the published point
    forces (the wrench's exact-cone distribution, or the point forces) use at
    most 1 - margin of the plan's friction."""
    sequence = load_scenario(scenario).sequence
    intervals = max(int(round(10 * (sequence.duration + 0.2))), 2 * len(sequence.phases) + 2)
    margin = 0.2
    ocp = CentroidalOcp(robot, OcpSettings(control=control, friction_margin=margin), intervals,
                        effectors=sequence.effectors)
    solution = ocp.solve(sequence)
    assert solution.converged, solution.status
    assert max_friction_ratio(solution.trajectory, sequence, robot.mass * G0) <= 1 - margin + SOLVER_SLACK
