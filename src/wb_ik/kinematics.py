"""Task Jacobians and drift terms of the second-order IK.

Every task is linear in the generalised acceleration ``a``:
``task_acceleration = J a + drift`` where ``drift = dJ/dt v`` is what the task
accelerates with ``a = 0``. Call :func:`update_kinematics` once per control
step, then read the tasks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

LOCAL_WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass(frozen=True)
class TaskTerms:
    """A task's current value, rate, Jacobian and drift (world frame).

    Attributes:
        jacobian: d(rate)/dv, shape (m, nv).
        drift: Task acceleration at a = 0, shape (m,).
        rate: Task velocity (or momentum) J v, shape (m,).
    """

    jacobian: np.ndarray
    drift: np.ndarray
    rate: np.ndarray


def update_kinematics(model: pin.Model, data: pin.Data, q: np.ndarray, v: np.ndarray) -> None:
    """Everything the tasks read, for the state (q, v) and a = 0.

    Computes the centroidal momentum matrix and its time variation, the
    placements, velocities and zero-acceleration accelerations of every
    joint and frame, the joint Jacobians, the CoM with its velocity and
    drift, and the CoM Jacobian.
    """
    pin.computeCentroidalMapTimeVariation(model, data, q, v)
    pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
    pin.computeJointJacobians(model, data)
    pin.updateFramePlacements(model, data)
    pin.centerOfMass(model, data, pin.KinematicLevel.ACCELERATION, False)
    pin.jacobianCenterOfMass(model, data, True)


def com_task(data: pin.Data, v: np.ndarray) -> TaskTerms:
    """CoM: ``d2c/dt2 = J_com a + drift`` (pin.jacobianCenterOfMass, and
    pin.centerOfMass evaluated at (q, v, 0))."""
    return TaskTerms(data.Jcom, data.acom[0], data.vcom[0])


def angular_momentum_task(data: pin.Data, v: np.ndarray) -> TaskTerms:
    """Angular momentum about the CoM through the centroidal momentum
    matrix: ``dL/dt = A_g,ang a + (dA_g/dt v)_ang``, ``L = A_g,ang v``."""
    ag = data.Ag[3:]
    return TaskTerms(ag, data.dAg[3:] @ v, ag @ v)


def frame_task(model: pin.Model, data: pin.Data, frame_id: int) -> TaskTerms:
    """Frame origin linear and angular motion in the world axes:
    ``[d2p/dt2; dw/dt] = J a + drift`` (classical, not spatial, linear
    acceleration, so it is the second derivative of the origin)."""
    jacobian = pin.getFrameJacobian(model, data, frame_id, LOCAL_WORLD_ALIGNED)
    drift = pin.getFrameClassicalAcceleration(model, data, frame_id, LOCAL_WORLD_ALIGNED).vector
    rate = pin.getFrameVelocity(model, data, frame_id, LOCAL_WORLD_ALIGNED).vector
    return TaskTerms(jacobian, drift, rate)


def placement_error(position_target: np.ndarray, rotation_target: np.ndarray,
                    placement: pin.SE3) -> np.ndarray:
    """Error [p_target - p; log3(R_target R^T)] in the world axes [m, rad],
    shape (6,): the velocity that, held for 1 s, closes it to first order."""
    error = np.empty(6)
    error[:3] = position_target - placement.translation
    error[3:] = pin.log3(rotation_target @ placement.rotation.T)
    return error


def frame_wrench(points_in_frame: np.ndarray, rotation: np.ndarray, forces: np.ndarray) -> np.ndarray:
    """Point forces at a frame's contact points as one wrench at the frame's origin,
    world axes: ``[sum f; sum (R p) x f]`` [N, N m], shape (6,).

    Args:
        points_in_frame: Contact points in the frame [m], shape (P, 3).
        rotation: The frame's orientation in the world, shape (3, 3).
        forces: World forces at those points [N], shape (P, 3).
    """
    offsets = points_in_frame @ rotation.T
    return np.concatenate([forces.sum(axis=0), np.cross(offsets, forces).sum(axis=0)])


def heading_yaw(rotations: list[np.ndarray]) -> float:
    """Circular mean of the yaws of rotations (their x axis in the ground
    plane) [rad]; 0 for an empty list."""
    if not rotations:
        return 0.0
    return float(np.arctan2(sum(r[1, 0] for r in rotations), sum(r[0, 0] for r in rotations)))


def level_error(rotation: np.ndarray, yaw: float) -> np.ndarray:
    """Rotation vector (world axes) from ``rotation`` to the level frame of
    heading ``yaw``: ``log3(Rz(yaw) R^T)`` [rad], shape (3,)."""
    cos, sin = np.cos(yaw), np.sin(yaw)
    level = np.array([[cos, -sin, 0.0], [sin, cos, 0.0], [0.0, 0.0, 1.0]])
    return pin.log3(level @ rotation.T)
