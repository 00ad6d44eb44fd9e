"""Task Jacobians and drift terms of the IK against finite differences."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from centroidal_lpg.contacts import rotation_from_rpy
from centroidal_lpg.robot import load_robot
from wb_ik.kinematics import (angular_momentum_task, com_task, frame_task, heading_yaw, level_error,
                              placement_error, update_kinematics)

STEP = 1e-6


def random_state(robot, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Configuration near the reference posture and a random velocity."""
    model = robot.model
    q = pin.integrate(model, robot.q_reference, 0.3 * rng.standard_normal(model.nv))
    return q, rng.standard_normal(model.nv)


def evaluate(robot, task: str, q: np.ndarray, v: np.ndarray):
    """Task terms at (q, v); frames are named ``frame:<effector>``."""
    model, data = robot.model, robot.model.createData()
    update_kinematics(model, data, q, v)
    if task == "com":
        return com_task(data, v), data.com[0].copy()
    if task == "momentum":
        return angular_momentum_task(data, v), None
    frame_id = robot.frame_ids[task.split(":")[1]]
    return frame_task(model, data, frame_id), data.oMf[frame_id].copy()


TASKS = [("talos", "com"), ("talos", "momentum"), ("talos", "frame:left_sole"), ("talos", "frame:right_gripper"),
         ("solo12", "com"), ("solo12", "momentum"), ("solo12", "frame:FL_FOOT")]


@pytest.mark.parametrize("robot_name,task", TASKS)
def test_drift_is_the_task_acceleration_at_zero_joint_acceleration(robot_name, task):
    # Along q(t) = q (+) t v (constant v, i.e. a = 0), d/dt (J v) must equal the drift.
    robot = load_robot(robot_name)
    rng = np.random.default_rng(10)
    for _ in range(5):
        q, v = random_state(robot, rng)
        terms, _ = evaluate(robot, task, q, v)
        after, _ = evaluate(robot, task, pin.integrate(robot.model, q, STEP * v), v)
        before, _ = evaluate(robot, task, pin.integrate(robot.model, q, -STEP * v), v)
        np.testing.assert_allclose(terms.rate, terms.jacobian @ v, atol=1e-10)
        np.testing.assert_allclose(terms.drift, (after.rate - before.rate) / (2 * STEP),
                                   atol=1e-5 * max(1.0, np.abs(terms.drift).max()))


@pytest.mark.parametrize("robot_name,task", [t for t in TASKS if t[1] != "momentum"])
def test_jacobian_matches_finite_differences_of_the_task(robot_name, task):
    robot = load_robot(robot_name)
    rng = np.random.default_rng(11)
    model = robot.model
    for _ in range(3):
        q, v = random_state(robot, rng)
        terms, value = evaluate(robot, task, q, v)
        numeric = np.zeros_like(terms.jacobian)
        for i in range(model.nv):
            dq = np.zeros(model.nv)
            dq[i] = STEP
            _, plus = evaluate(robot, task, pin.integrate(model, q, dq), v)
            _, minus = evaluate(robot, task, pin.integrate(model, q, -dq), v)
            if task == "com":
                numeric[:, i] = (plus - minus) / (2 * STEP)
            else:  # world-aligned linear velocity and world angular velocity of the frame
                numeric[:3, i] = (plus.translation - minus.translation) / (2 * STEP)
                numeric[3:, i] = pin.log3(plus.rotation @ minus.rotation.T) / (2 * STEP)
        np.testing.assert_allclose(terms.jacobian, numeric, atol=1e-6)


def test_angular_momentum_map_matches_pinocchio_centroidal_momentum():
    robot = load_robot("talos")
    rng = np.random.default_rng(12)
    for _ in range(5):
        q, v = random_state(robot, rng)
        terms, _ = evaluate(robot, "momentum", q, v)
        momentum = pin.computeCentroidalMomentum(robot.model, robot.model.createData(), q, v)
        np.testing.assert_allclose(terms.rate, momentum.angular, atol=1e-10)


def test_placement_and_level_errors_are_rotation_vectors():
    rng = np.random.default_rng(13)
    for _ in range(20):
        rotation = rotation_from_rpy(*rng.uniform(-1, 1, 3))
        omega = rng.uniform(-0.5, 0.5, 3)
        target = pin.exp3(omega) @ rotation
        placement = pin.SE3(rotation, rng.standard_normal(3))
        position = rng.standard_normal(3)
        error = placement_error(position, target, placement)
        np.testing.assert_allclose(error[:3], position - placement.translation)
        np.testing.assert_allclose(error[3:], omega, atol=1e-12)
        # Rotating by the level error gives the level frame of that heading.
        yaw = rng.uniform(-np.pi, np.pi)
        corrected = pin.exp3(level_error(rotation, yaw)) @ rotation
        np.testing.assert_allclose(corrected, rotation_from_rpy(0.0, 0.0, yaw), atol=1e-12)


def test_heading_is_the_circular_mean_yaw():
    assert heading_yaw([]) == 0.0
    assert heading_yaw([rotation_from_rpy(0.1, -0.2, 0.4)]) == pytest.approx(0.4)
    # Across the +-pi cut, the mean of 3 and -3 rad is pi, not 0.
    assert abs(heading_yaw([rotation_from_rpy(0, 0, 3.0), rotation_from_rpy(0, 0, -3.0)])) == pytest.approx(np.pi)
    assert heading_yaw([rotation_from_rpy(0, 0, 0.2), rotation_from_rpy(0, 0, 0.6)]) == pytest.approx(0.4)
