"""Scene bags for the viz tests: the whole-body IK (wb_ik) tracking the
quasi-static reference of a scenario, cut to its first seconds."""

from __future__ import annotations

import functools
from dataclasses import replace
from pathlib import Path

import numpy as np

from centroidal_lpg.trajectory import CentroidalTrajectory
from centroidal_lpg.viz.ik_bag import ik_motion


@functools.lru_cache(maxsize=None)
def scenario_motion(scenario: str, duration: float, dt: float = 0.02):
    """(robot, scenario, times (N,), q (N, nq), reference) for t <= ``duration`` [s]."""
    robot, loaded, times, q, reference = ik_motion(scenario, dt)
    keep = times <= duration + 1e-9
    return robot, loaded, times[keep], q[keep], reference


def reference_slice(reference: CentroidalTrajectory, duration: float) -> CentroidalTrajectory:
    """The knots of ``reference`` up to ``duration`` [s]."""
    keep = reference.times <= duration + 1e-9
    return replace(reference, times=reference.times[keep], com=reference.com[keep],
                   com_velocity=reference.com_velocity[keep], com_acceleration=reference.com_acceleration[keep],
                   angular_momentum=reference.angular_momentum[keep],
                   angular_momentum_rate=reference.angular_momentum_rate[keep],
                   contact_forces={k: v[keep] for k, v in reference.contact_forces.items()})


def write_test_bag(path: Path, scenario: str = "flat_walk", duration: float = 1.5
                   ) -> tuple[Path, np.ndarray, np.ndarray, CentroidalTrajectory]:
    """Write the IK motion's scene bag; returns (bag, times, q, reference)."""
    from centroidal_lpg.viz.bag import write_motion_bag

    robot, loaded, times, q, reference = scenario_motion(scenario, duration)
    write_motion_bag(path, robot, loaded.sequence, times, q, reference, loaded.terrain, max_faces=200)
    return path, times, q, reference


def assert_tf_matches_joint_states(scene, robot, atol: float = 1e-9) -> int:
    """Every ``/tf`` message of a read scene, composed with ``/tf_static``,
    places every link where Pinocchio's forward kinematics of the joint
    state and base pose of the same stamp puts it. Returns the frames checked."""
    import pinocchio as pin

    from centroidal_lpg.viz.bag import compose_tf
    from centroidal_lpg.viz.kinematics import LinkKinematics, q_from_joint_state

    joints = {round(t, 6): (names, positions) for t, names, positions in scene.joint_states}
    bases = {round(t, 6): (position, quaternion) for t, position, quaternion in scene.base_poses}
    kinematics = LinkKinematics(robot.model)
    data = robot.model.createData()
    edges = dict(scene.static_edges)
    for stamp, (_, dynamic) in zip(scene.tf_stamps, scene.tf):
        edges.update(dynamic)
        world = compose_tf(edges)
        names, positions = joints[round(stamp, 6)]
        position, quaternion = bases[round(stamp, 6)]
        q = q_from_joint_state(robot.model, names, positions, position, quaternion, robot.q_reference)
        pin.framesForwardKinematics(robot.model, data, q)
        for link, frame_id in kinematics.link_frame_ids.items():
            np.testing.assert_allclose(world[link], data.oMf[frame_id].homogeneous, rtol=0.0, atol=atol,
                                       err_msg=f"{link} at stamp {stamp:.3f} s")
    return len(scene.tf)
