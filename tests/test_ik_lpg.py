"""Whole-body IK on the LPG's centroidal plans (issue 6 validation): for every
scenario of config/scenarios and every sequence of wb_ik.motions.LPG_MOTIONS,
the OCP's plan is tracked with CoM error <= 1 cm RMS, feet in contact
drifting <= 1 mm and no joint limit violated."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from centroidal_lpg.ocp import CentroidalOcp, OcpSettings
from centroidal_lpg.robot import CONFIG_DIR, load_robot
from centroidal_lpg.scenario import load_scenario
from wb_ik import WholeBodyIk

from wb_ik.motions import LPG_MOTIONS

DT = 0.005
PLANS = [(name, None) for name in sorted(p.stem for p in (CONFIG_DIR / "scenarios").glob("*.yaml"))] + [
    (f"{robot}:{name}", make) for robot, motions in LPG_MOTIONS.items() for name, make in motions.items()]


def lpg_plan(robot, sequence):
    """The OCP over the whole sequence (its default window: + 0.2 s at rest), built for
    this sequence (an OCP reused for a second, different sequence did not converge)."""
    # point forces: Solo-12's point contacts have no 6D CWC for the wrench control
    settings = OcpSettings.from_yaml(control="forces")
    intervals = max(4, int(round((sequence.duration + 0.2) * settings.intervals_per_second)))
    return CentroidalOcp(robot, settings, intervals).solve(sequence)


@pytest.mark.slow
@pytest.mark.parametrize("name,make", PLANS, ids=[name for name, _ in PLANS])
def test_lpg_plan_is_tracked_by_the_whole_body(name, make):
    sequence = load_scenario(name).sequence if make is None else make()
    robot = load_robot(sequence.robot)
    solution = lpg_plan(robot, sequence)
    assert solution.converged, solution.status
    result = WholeBodyIk(robot).track(sequence, solution.trajectory, DT)
    report = result.report
    assert report.qp_failures == 0, report.message
    assert report.com_rms_m <= 0.01, report.message
    assert report.contact_drift_m <= 0.001, report.message
    assert report.limit_violations == 0, report.message
    assert report.touchdown_error_m <= 0.005, report.message
    # Every contact of the last phase is where the plan put it.
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, result.q[-1])
    for patch in sequence.phases[-1].contacts:
        reached = data.oMf[robot.frame_ids[patch.effector]].translation
        np.testing.assert_allclose(reached, patch.position_world, atol=5e-3)
