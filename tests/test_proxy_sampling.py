"""Sampled configurations really satisfy the contact rules."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from centroidal_lpg.robot import example_robot_data_dir, load_robot
from proxy_learning.sampling import JointSampler, JointSampling, joint_ranges, load_learning_spec, sample_effector


def independent_collision_model(robot):
    geometry = pin.buildGeomFromUrdf(robot.model, str(robot.config.urdf_path), pin.GeometryType.COLLISION,
                                     package_dirs=[str(example_robot_data_dir().parent.parent)])
    geometry.addAllCollisionPairs()
    pin.removeCollisionPairs(robot.model, geometry, str(robot.config.srdf_path))
    return geometry, pin.GeometryData(geometry)


@pytest.mark.parametrize("robot_name,effector", [("talos", "right_sole"), ("talos", "left_gripper"),
                                                 ("solo12", "FL_FOOT")])
def test_sampled_configurations_satisfy_normal_and_collision_rules(robot_name, effector):
    spec = load_learning_spec(robot_name)
    rule = spec.rules[effector]
    samples = sample_effector(robot_name, rule, 40, np.random.SeedSequence(7), spec.joints,
                              processes=1, chunk_size=20, progress=False)
    robot = load_robot(robot_name)
    model, data = robot.model, robot.model.createData()
    geometry, geometry_data = independent_collision_model(robot)
    frame_id = model.getFrameId(rule.frame)
    lower, upper = joint_ranges(model, spec.joints.range_clip_rad)
    assert samples.configurations.shape == (40, model.nq)
    assert samples.rejected_normal > 0 and samples.drawn == 40 + samples.rejected_normal + samples.rejected_collision
    for q, com_in_contact in zip(samples.configurations, samples.com_in_contact):
        assert np.all(q[7:] >= lower) and np.all(q[7:] <= upper)
        np.testing.assert_array_equal(q[:7], [0, 0, 0, 0, 0, 0, 1])
        pin.framesForwardKinematics(model, data, q)
        placement = data.oMf[frame_id]
        if rule.normal == "frame_z":
            normal = placement.rotation[:, 2]
        else:
            normal = data.oMi[model.getJointId(rule.normal)].translation - placement.translation
        angle = math.degrees(math.acos(normal[2] / np.linalg.norm(normal)))
        assert angle <= rule.max_angle_deg
        assert not pin.computeCollisions(model, data, geometry, geometry_data, q, False)
        com_world = pin.centerOfMass(model, data, q)
        axes = placement.rotation if rule.axes == "frame" else np.eye(3)
        np.testing.assert_allclose(com_in_contact, axes.T @ (com_world - placement.translation), atol=1e-12)


def test_sampling_depends_on_seed_not_on_process_count():
    spec = load_learning_spec("solo12")
    rule = spec.rules["HR_FOOT"]
    one = sample_effector("solo12", rule, 30, np.random.SeedSequence(3), spec.joints,
                          processes=1, chunk_size=10, progress=False)
    two = sample_effector("solo12", rule, 30, np.random.SeedSequence(3), spec.joints,
                          processes=2, chunk_size=10, progress=False)
    np.testing.assert_array_equal(one.configurations, two.configurations)
    other = sample_effector("solo12", rule, 30, np.random.SeedSequence(4), spec.joints,
                            processes=1, chunk_size=10, progress=False)
    assert not np.allclose(one.configurations, other.configurations)


def test_pool_context_avoids_fork_while_other_threads_run():
    import threading

    from proxy_learning.sampling import pool_context

    stop = threading.Event()
    worker = threading.Thread(target=stop.wait)
    worker.start()
    try:
        assert pool_context().get_start_method() == "forkserver"
    finally:
        stop.set()
        worker.join()


def test_posture_draws_are_the_truncated_gaussian_around_the_reference():
    """Joints far from their limits follow N(q_ref, spread²); near a limit
    the draws pile up inside it, never beyond; the same seed repeats."""
    robot = load_robot("talos")
    sampler = JointSampler(robot, JointSampling("posture", 0.5))
    rng = np.random.default_rng(11)
    draws = np.array([sampler.draw(rng) for _ in range(4000)])
    assert np.all(draws >= sampler.lower) and np.all(draws <= sampler.upper)
    reference = robot.q_reference[7:]
    # torso_1 (±1.31 rad, reference 0): truncation at 2.6 spreads barely shows
    torso = robot.model.joints[robot.model.getJointId("torso_1_joint")].idx_q - 7
    assert draws[:, torso].mean() == pytest.approx(reference[torso], abs=0.03)  # 4 standard errors
    assert draws[:, torso].std() == pytest.approx(0.5, rel=0.06)
    # knee (limit 0 at 1.7 spreads below the reference 0.86): no draw below it
    knee = robot.model.joints[robot.model.getJointId("leg_right_4_joint")].idx_q - 7
    assert draws[:, knee].min() >= 0.0 and draws[:, knee].mean() > reference[knee]
    again = np.array([sampler.draw(np.random.default_rng(11)) for _ in range(1)])
    np.testing.assert_array_equal(again[0], draws[0])
