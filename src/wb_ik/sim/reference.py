"""References for the tracking controller built from a contact sequence and a
centroidal trajectory: contacts and planned forces of the phase, CoM and
angular momentum, swing-effector targets (wb_ik's swing trajectories),
posture.

The whole-body posture comes from the IK when it is given (joint trajectory
q, v, a); without it the controller tracks the centroidal trajectory and the
swing feet directly in its QP, with the reference posture in the null space.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from centroidal_lpg.contacts import ContactSequence
from centroidal_lpg.robot import RobotModel
from centroidal_lpg.trajectory import CentroidalTrajectory

from ..settings import SwingShape
from ..swing import ContactSchedule, SwingInterval, SwingTrajectory, swing_trajectory
from .controller import WholeBodyReference


@dataclass(frozen=True)
class JointTrajectory:
    """A whole-body trajectory on a time grid (what the IK produces).

    Attributes:
        times: Sequence times [s], shape (N,).
        q: Configurations, shape (N, nq).
        v: Velocities, shape (N, nv).
        a: Accelerations, shape (N, nv).
    """

    times: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray

    def sample(self, model: pin.Model, time: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, v, a) at ``time`` [s]: q interpolated on the configuration
        manifold, v and a linearly; clamped to the grid."""
        t = float(np.clip(time, self.times[0], self.times[-1]))
        k = int(np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, len(self.times) - 2))
        h = self.times[k + 1] - self.times[k]
        s = 0.0 if h <= 0 else (t - self.times[k]) / h
        q = pin.interpolate(model, self.q[k], self.q[k + 1], s)
        return q, (1 - s) * self.v[k] + s * self.v[k + 1], (1 - s) * self.a[k] + s * self.a[k + 1]


def initial_configuration(robot: RobotModel, sequence: ContactSequence) -> np.ndarray:
    """Reference posture with its base moved horizontally so that the soles'
    midpoint is the midpoint of the first phase's placements."""
    q = robot.q_reference.copy()
    first = sequence.phases[0]
    names = [c.effector for c in first.contacts if c.effector in robot.frame_ids]
    planned = np.mean([first.contact(n).position_world for n in names], axis=0)
    actual = np.mean([robot.transform_effector_to_world(q, n)[:3, 3] for n in names], axis=0)
    q[:2] += (planned - actual)[:2]
    return q


class PlanReference:
    """Whole-body references along a plan.

    Args:
        robot: The robot.
        sequence: Contact sequence (placements and timing).
        trajectory: Centroidal trajectory (CoM, L, planned forces).
        posture: Posture held in the null space when no joint trajectory is
            given (default: the reference posture), shape (nq,).
        joints: The IK's whole-body trajectory, if any.
        swing_shape: Apex clearance and lift fraction of the swings (the IK's).
    """

    def __init__(self, robot: RobotModel, sequence: ContactSequence, trajectory: CentroidalTrajectory,
                 posture: np.ndarray | None = None, joints: JointTrajectory | None = None,
                 swing_shape: SwingShape = SwingShape()) -> None:
        self.robot = robot
        self.sequence = sequence
        self.trajectory = trajectory
        self.posture = robot.q_reference.copy() if posture is None else np.asarray(posture, dtype=float)
        self.joints = joints
        self.swing_shape = swing_shape
        self.schedule = ContactSchedule(sequence)
        self._swings: dict[tuple[str, float], SwingTrajectory] = {}

    def _swing(self, interval: SwingInterval) -> SwingTrajectory:
        key = (interval.effector, interval.t_start)
        swing = self._swings.get(key)
        if swing is None:
            # A swing from the air starts where the posture puts the effector.
            start = self.robot.transform_effector_to_world(self.posture, interval.effector)
            footprint = self.robot.config.effectors[interval.effector].points_in_contact_frame
            swing = self._swings[key] = swing_trajectory(interval, start, self.swing_shape.clearance,
                                                         self.swing_shape.lift_fraction, footprint)
        return swing

    def replace_trajectory(self, trajectory: CentroidalTrajectory) -> None:
        """Track a re-planned centroidal trajectory from now on."""
        self.trajectory = trajectory

    def at(self, time: float) -> WholeBodyReference:
        """Reference at sequence time ``time`` [s]."""
        phase = self.sequence.phase_at(time)  # the pipeline's one boundary rule; the last phase after the end
        contacts = tuple(c.effector for c in phase.contacts if c.effector in self.robot.frame_ids)
        centroidal = self.trajectory.state_at(time)
        forces = {c: centroidal.contact_forces[c] for c in contacts if c in centroidal.contact_forces}
        targets = {}
        for effector in self.sequence.effectors:
            interval = self.schedule.active(effector, time)
            if isinstance(interval, SwingInterval) and effector in self.robot.frame_ids:
                targets[effector] = self._swing(interval).sample(time)
        if self.joints is not None:
            q, v, a = self.joints.sample(self.robot.model, time)
        else:
            q, v, a = self.posture, np.zeros(self.robot.model.nv), np.zeros(self.robot.model.nv)
        return WholeBodyReference(time, q, v, a, contacts, forces, centroidal, targets)
