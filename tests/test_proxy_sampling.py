"""Sampled configurations really satisfy the contact rules."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from centroidal_lpg.robot import example_robot_data_dir, load_robot
from proxy_learning.sampling import joint_ranges, load_learning_spec, sample_effector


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
    samples = sample_effector(robot_name, rule, 40, np.random.SeedSequence(7), spec.joint_range_clip,
                              processes=1, chunk_size=20, progress=False)
    robot = load_robot(robot_name)
    model, data = robot.model, robot.model.createData()
    geometry, geometry_data = independent_collision_model(robot)
    frame_id = model.getFrameId(rule.frame)
    lower, upper = joint_ranges(model, spec.joint_range_clip)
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
    one = sample_effector("solo12", rule, 30, np.random.SeedSequence(3), spec.joint_range_clip,
                          processes=1, chunk_size=10, progress=False)
    two = sample_effector("solo12", rule, 30, np.random.SeedSequence(3), spec.joint_range_clip,
                          processes=2, chunk_size=10, progress=False)
    np.testing.assert_array_equal(one.configurations, two.configurations)
    other = sample_effector("solo12", rule, 30, np.random.SeedSequence(4), spec.joint_range_clip,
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
