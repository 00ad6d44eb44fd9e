"""Tracking controller QP and the plan references: the QP's torques satisfy
the equations of motion with its contact forces inside the friction cones,
swing targets meet their boundary conditions, the quasi-static plan is
dynamically consistent."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from centroidal_lpg.contacts import ContactPatch, Step, expand_steps
from centroidal_lpg.robot import load_robot
from centroidal_lpg.trajectory import GRAVITY, CentroidalState
from wb_ik.sim import ControllerSettings, TrackingController, WholeBodyReference, build_mujoco_robot
from wb_ik.sim.controller import standing_forces
from wb_ik.sim.reference import PlanReference, quasi_static_trajectory, swing_target


@pytest.fixture(scope="module")
def robot():
    return load_robot("talos")


def _patch(effector: str, x: float, y: float) -> ContactPatch:
    return ContactPatch(effector, np.array([x, y, 0.0]), np.eye(3), 0.3)


def one_step_sequence():
    steps = [Step("right_sole", _patch("right_sole", 0.1, -0.085), 0.8, 1.0)]
    return expand_steps("talos", [_patch("left_sole", 0.0, 0.085), _patch("right_sole", 0.0, -0.085)],
                        steps, 1.0, 1.0)


@pytest.mark.parametrize("preset", ["joint_space", "task_space"])
def test_qp_torques_satisfy_dynamics_and_cones(robot, preset):
    """On seeded perturbed standing states, tau and f from the QP satisfy
    M dv + h = S^T tau + J^T f (with the joint damping the plant adds), the
    point forces lie in the controller's friction pyramid, and |tau| stays
    within the URDF limits."""
    mj = build_mujoco_robot(robot)
    settings = getattr(ControllerSettings, preset)()
    controller = TrackingController(robot, mj.effort_limit, mj.joint_damping, 0.05, settings)
    model = controller.model
    data = model.createData()
    contacts = ("left_sole", "right_sole")
    q0 = robot.q_reference
    rng = np.random.default_rng(3)
    for _ in range(10):
        q = pin.integrate(model, q0, np.r_[np.zeros(6), rng.normal(scale=0.05, size=model.nv - 6)])
        v = np.r_[np.zeros(6), rng.normal(scale=0.2, size=model.nv - 6)]
        centroidal = CentroidalState(0.0, robot.com(q0), np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3))
        reference = WholeBodyReference(0.0, q0, np.zeros(model.nv), np.zeros(model.nv), contacts,
                                       standing_forces(robot, q0, contacts), centroidal)
        out = controller.compute(q, v, reference)
        assert "SOLVED" in out.qp_status
        pin.computeAllTerms(model, data, q, v)
        mass_matrix = np.triu(data.M) + np.triu(data.M, 1).T
        generalized = np.zeros(model.nv)
        for contact in contacts:
            frame_id = robot.frame_ids[contact]
            jacobian = pin.getFrameJacobian(model, data, frame_id, pin.LOCAL_WORLD_ALIGNED)
            rotation = data.oMf[frame_id].rotation
            for point, force in zip(robot.config.effectors[contact].points_in_contact_frame,
                                    out.contact_forces[contact]):
                offset = rotation @ point
                point_jacobian = jacobian[:3] - pin.skew(offset) @ jacobian[3:]
                generalized += point_jacobian.T @ force
                normal, tangential = force @ rotation[:, 2], force - (force @ rotation[:, 2]) * rotation[:, 2]
                assert normal >= settings.min_normal_force - 1e-5
                assert np.abs(tangential @ rotation[:, 0]) <= settings.friction_coefficient / np.sqrt(2) * normal + 1e-5
                assert np.abs(tangential @ rotation[:, 1]) <= settings.friction_coefficient / np.sqrt(2) * normal + 1e-5
        actuation = np.r_[np.zeros(6), out.torque - mj.joint_damping * v[6:]]
        residual = mass_matrix @ out.acceleration + data.nle - actuation - generalized
        if not out.saturated:
            assert np.abs(residual).max() < 1e-4 * robot.mass
        assert np.all(np.abs(out.torque) <= mj.effort_limit + 1e-9)


def test_swing_target_boundary_conditions_and_derivatives():
    lift_off, touch_down = _patch("right_sole", 0.0, -0.085), _patch("right_sole", 0.3, -0.1)
    start, end = 1.0, 1.8
    at_start = swing_target(lift_off, touch_down, start, end, start)
    at_end = swing_target(lift_off, touch_down, start, end, end)
    np.testing.assert_allclose(at_start.position, lift_off.position_world, atol=1e-12)
    np.testing.assert_allclose(at_end.position, touch_down.position_world, atol=1e-12)
    for sample in (at_start, at_end):
        np.testing.assert_allclose(sample.velocity, 0.0, atol=1e-12)
        np.testing.assert_allclose(sample.acceleration, 0.0, atol=1e-9)
    assert swing_target(lift_off, touch_down, start, end, 1.4).position[2] == pytest.approx(0.05)
    rng = np.random.default_rng(4)
    h = 1e-5
    for t in rng.uniform(start + 0.01, end - 0.01, size=10):
        before, now, after = (swing_target(lift_off, touch_down, start, end, t + d) for d in (-h, 0.0, h))
        np.testing.assert_allclose((after.position - before.position) / (2 * h), now.velocity, atol=1e-6)
        np.testing.assert_allclose((after.velocity - before.velocity) / (2 * h), now.acceleration, atol=1e-4)


def test_quasi_static_plan_is_dynamically_consistent(robot):
    """Sum of the planned forces = m (ddc - g) and their moment about the CoM
    = dL/dt = 0 at every knot; forces are zero off contact; the CoM is above
    the stance foot during single support."""
    sequence = one_step_sequence()
    trajectory = quasi_static_trajectory(robot, sequence, com_height=0.87)
    np.testing.assert_allclose(trajectory.total_force(),
                               robot.mass * (trajectory.com_acceleration - GRAVITY), atol=1e-6)
    for k, t in enumerate(trajectory.times):
        phase = sequence.phase_at(min(t, sequence.duration - 1e-9))
        moment = np.zeros(3)
        for patch in phase.contacts:
            points = robot.config.effectors[patch.effector].points_in_contact_frame + patch.position_world
            moment += np.cross(points - trajectory.com[k], trajectory.contact_forces[patch.effector][k]).sum(axis=0)
        np.testing.assert_allclose(moment, 0.0, atol=1e-6)
        if "right_sole" not in phase.effectors:
            assert np.all(trajectory.contact_forces["right_sole"][k] == 0.0)
            np.testing.assert_allclose(trajectory.com[k, :2], [0.0, 0.085], atol=1e-12)
    # Min-jerk waypoints: the CoM path is C2, so its velocity is continuous.
    np.testing.assert_allclose(np.gradient(trajectory.com, trajectory.times, axis=0), trajectory.com_velocity,
                               atol=0.01)


def test_plan_reference_swing_and_contacts(robot):
    sequence = one_step_sequence()
    trajectory = quasi_static_trajectory(robot, sequence, com_height=0.87)
    reference = PlanReference(robot, sequence, trajectory)
    during = reference.at(1.4)
    assert during.contacts == ("left_sole",)
    assert set(during.effector_targets) == {"right_sole"}
    assert during.effector_targets["right_sole"].position[2] > 0.04
    after = reference.at(2.0)
    assert set(after.contacts) == {"left_sole", "right_sole"} and not after.effector_targets
    np.testing.assert_allclose(after.centroidal.com, trajectory.state_at(2.0).com)
