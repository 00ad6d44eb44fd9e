"""Tracking controller QP and the plan references: the QP's torques satisfy
the equations of motion with its contact forces inside the friction cones;
the references switch contacts and swing targets with the plan."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from centroidal_lpg.contacts import PHASE_TIME_TOLERANCE, ContactPatch, Step, expand_steps
from centroidal_lpg.trajectory import CentroidalState
from wb_ik.sim import ControllerSettings, TrackingController, WholeBodyReference, build_mujoco_robot
from wb_ik.sim.controller import standing_forces
from wb_ik.reference import quasi_static_reference
from wb_ik.sim.reference import PlanReference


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


def test_plan_reference_swing_and_contacts(robot):
    """During the swing the free foot gets a target that leaves the lift-off
    placement and reaches the touch-down placement at rest; outside it every
    foot is a contact and the centroidal reference is the plan's. The
    boundaries follow the pipeline's one rule (contacts.PHASE_TIME_TOLERANCE):
    the lifting foot is no longer a contact at its lift-off, the landing foot
    is a contact from its touch-down, and a time within the tolerance before
    the touch-down is at it."""
    sequence = one_step_sequence()
    trajectory = quasi_static_reference(robot, sequence)
    reference = PlanReference(robot, sequence, trajectory)
    lift_off, touch_down = sequence.start_times[1], sequence.start_times[2]
    during = reference.at(0.5 * (lift_off + touch_down))
    assert during.contacts == ("left_sole",)
    assert set(during.effector_targets) == {"right_sole"}
    assert during.effector_targets["right_sole"].position[2] >= 0.05 - 1e-9
    last_swing_time = touch_down - 2 * PHASE_TIME_TOLERANCE  # the swing's last time outside the tolerance
    for time, patch in ((lift_off, sequence.phases[0].contact("right_sole")),
                        (last_swing_time, sequence.phases[2].contact("right_sole"))):
        at = reference.at(time)
        assert at.contacts == ("left_sole",)
        target = at.effector_targets["right_sole"]
        np.testing.assert_allclose(target.position, patch.position_world, atol=1e-6)
        np.testing.assert_allclose(target.velocity, 0.0, atol=1e-5)
        np.testing.assert_allclose(target.rotation, patch.rotation_world, atol=1e-9)
    for time in (touch_down - 1e-9, touch_down):  # at the touch-down by the one rule
        at = reference.at(time)
        assert set(at.contacts) == {"left_sole", "right_sole"} and not at.effector_targets
    after = reference.at(touch_down + 0.1)
    assert set(after.contacts) == {"left_sole", "right_sole"} and not after.effector_targets
    np.testing.assert_allclose(after.centroidal.com, trajectory.state_at(touch_down + 0.1).com)


def test_qp_keeps_joints_within_their_limits(robot):
    """An elbow 0.01 rad from its limit and moving towards it, its posture
    target beyond the limit: the QP brakes it so that q + v h + a h^2 / 2
    stays inside every joint's limits over the horizon."""
    mj = build_mujoco_robot(robot)
    settings = ControllerSettings.task_space()
    controller = TrackingController(robot, mj.effort_limit, mj.joint_damping, 0.05, settings)
    model = controller.model
    elbow = model.joints[model.getJointId("arm_left_4_joint")]
    q = robot.q_reference.copy()
    v = np.zeros(model.nv)
    upper = model.upperPositionLimit[elbow.idx_q]
    q[elbow.idx_q] = upper - 0.01
    v[elbow.idx_v] = 0.5  # reaches the limit in 0.02 s if nothing brakes it
    contacts = ("left_sole", "right_sole")
    centroidal = CentroidalState(0.0, robot.com(q), np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3))
    target = robot.q_reference.copy()
    target[elbow.idx_q] = upper + 0.5  # the posture asks to go through it
    reference = WholeBodyReference(0.0, target, np.zeros(model.nv), np.zeros(model.nv), contacts,
                                   standing_forces(robot, q, contacts), centroidal)
    out = controller.compute(q, v, reference)
    h = settings.joint_limit_horizon
    predicted = q[7:] + h * v[6:] + 0.5 * h**2 * out.acceleration[6:]
    assert np.all(predicted <= model.upperPositionLimit[7:] + 1e-6)
    assert np.all(predicted >= model.lowerPositionLimit[7:] - 1e-6)
    assert out.acceleration[elbow.idx_v] < 0.0  # it brakes


@pytest.mark.parametrize("limb_posture_weight, holds", [(ControllerSettings.limb_posture_weight, True), (1e-3, False)])
def test_leg_posture_does_not_drag_the_com(robot, limb_posture_weight, holds):
    """Standing in MuJoCo with the CoM reference 4 cm towards the left foot
    and 2 cm up: with the light limb posture the CoM settles within 5 mm of
    it; with the legs held at the reference posture as firmly as the rest of
    the body, the posture drags it back by more (the walks' CoM ran 2 cm low
    and their weight shifts fell short)."""
    from wb_ik.sim import Simulator

    simulator = Simulator(robot)
    q0 = robot.q_reference.copy()
    simulator.reset(q0)
    settings = ControllerSettings.task_space(limb_posture_weight=limb_posture_weight)
    controller = TrackingController(robot, simulator.mj.effort_limit, simulator.mj.joint_damping,
                                    simulator.settings.armature, settings)
    contacts = ("left_sole", "right_sole")
    goal = robot.com(q0) + np.array([0.0, 0.04, 0.02])
    centroidal = CentroidalState(0.0, goal, np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3))
    reference = WholeBodyReference(0.0, q0, np.zeros(robot.model.nv), np.zeros(robot.model.nv), contacts,
                                   standing_forces(robot, q0, contacts), centroidal)
    for _ in range(int(1.5 / simulator.timestep)):
        measured = simulator.measure()
        simulator.step(controller.compute(measured.q, measured.v, reference).torque)
    error = np.linalg.norm(simulator.measure().centroidal.com - goal)
    assert (error < 0.005) == holds, f"CoM {1000 * error:.1f} mm from its reference"
