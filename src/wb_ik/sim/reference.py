"""References for the tracking controller built from a contact sequence and a
centroidal trajectory: contacts and planned forces of the phase, CoM and
angular momentum, swing-foot targets, posture.

The whole-body posture comes from the IK when it is given (joint trajectory
q, v, a); without it the controller tracks the centroidal trajectory and the
swing feet directly in its QP, with the reference posture in the null space.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from centroidal_lpg.contacts import ContactPatch, ContactSequence
from centroidal_lpg.robot import RobotModel
from centroidal_lpg.trajectory import GRAVITY, CentroidalState, CentroidalTrajectory

from .controller import EffectorTarget, WholeBodyReference

SWING_HEIGHT = 0.05
"""Apex of the swing foot above the straight lift-off / touch-down line [m]."""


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


def _min_jerk(s: float) -> tuple[float, float, float]:
    """Quintic 0 -> 1 with zero velocity and acceleration at both ends, and
    its first two derivatives in s."""
    return (10 * s**3 - 15 * s**4 + 6 * s**5, 30 * s**2 - 60 * s**3 + 30 * s**4,
            60 * s - 180 * s**2 + 120 * s**3)


def _bump(s: float) -> tuple[float, float, float]:
    """64 s^3 (1 - s)^3: 0 at both ends with zero slope and curvature, 1 at s = 1/2."""
    return (64 * s**3 * (1 - s) ** 3, 192 * s**2 * (1 - s) ** 2 * (1 - 2 * s),
            384 * s * (1 - s) * (1 - 5 * s + 5 * s**2))


def swing_target(lift_off: ContactPatch, touch_down: ContactPatch, start_time: float, end_time: float,
                 time: float, height: float = SWING_HEIGHT) -> EffectorTarget:
    """Swing-foot target between two placements: min-jerk along the segment
    plus a vertical bump, zero velocity and acceleration at lift-off and
    touch-down (paper Sec. VI-A)."""
    duration = end_time - start_time
    s = float(np.clip((time - start_time) / duration, 0.0, 1.0))
    p, dp, ddp = _min_jerk(s)
    b, db, ddb = _bump(s)
    delta = touch_down.position_world - lift_off.position_world
    up = np.array([0.0, 0.0, height])
    position = lift_off.position_world + p * delta + b * up
    velocity = (dp * delta + db * up) / duration
    acceleration = (ddp * delta + ddb * up) / duration**2
    return EffectorTarget(position, velocity, acceleration, touch_down.rotation_world)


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
    """

    def __init__(self, robot: RobotModel, sequence: ContactSequence, trajectory: CentroidalTrajectory,
                 posture: np.ndarray | None = None, joints: JointTrajectory | None = None) -> None:
        self.robot = robot
        self.sequence = sequence
        self.trajectory = trajectory
        self.posture = robot.q_reference.copy() if posture is None else np.asarray(posture, dtype=float)
        self.joints = joints
        self._swings = self._swing_intervals()

    def _swing_intervals(self) -> dict[str, list[tuple[float, float, ContactPatch, ContactPatch]]]:
        """Per effector: (lift-off time, touch-down time, placements) of each swing."""
        starts = self.sequence.start_times
        swings: dict[str, list] = {}
        last: dict[str, tuple[float, ContactPatch]] = {}
        for index, phase in enumerate(self.sequence.phases):
            for patch in phase.contacts:
                if patch.effector in last:
                    end, previous = last[patch.effector]
                    if end < starts[index] - 1e-9:
                        swings.setdefault(patch.effector, []).append((end, starts[index], previous, patch))
                last[patch.effector] = (starts[index] + phase.duration, patch)
        return swings

    def replace_trajectory(self, trajectory: CentroidalTrajectory) -> None:
        """Track a re-planned centroidal trajectory from now on."""
        self.trajectory = trajectory

    def at(self, time: float) -> WholeBodyReference:
        """Reference at sequence time ``time`` [s]."""
        phase = self.sequence.phase_at(min(time, self.sequence.duration - 1e-9))
        contacts = tuple(c.effector for c in phase.contacts if c.effector in self.robot.frame_ids)
        centroidal = self.trajectory.state_at(time)
        forces = {c: centroidal.contact_forces[c] for c in contacts if c in centroidal.contact_forces}
        targets = {}
        for effector, intervals in self._swings.items():
            for start, end, lift_off, touch_down in intervals:
                if start <= time < end and effector not in contacts:
                    targets[effector] = swing_target(lift_off, touch_down, start, end, time)
        if self.joints is not None:
            q, v, a = self.joints.sample(self.robot.model, time)
        else:
            q, v, a = self.posture, np.zeros(self.robot.model.nv), np.zeros(self.robot.model.nv)
        return WholeBodyReference(time, q, v, a, contacts, forces, centroidal, targets)


def quasi_static_trajectory(robot: RobotModel, sequence: ContactSequence, com_height: float,
                            dt: float = 0.01) -> CentroidalTrajectory:
    """A centroidal trajectory that needs no optimisation: the CoM rests
    above the centre of each phase's support and moves between two such
    points by min-jerk during the phases that have more than one contact;
    L = 0; the forces carry m (ddc - g) with the centre of pressure of the
    linear inverted pendulum, split over the contact points by least norm.

    It is dynamically consistent (and feasible when the support phases are
    slow enough for the pendulum's CoP to stay inside the soles); it stands
    in for the centroidal OCP in tests of the controller.

    Args:
        robot: The robot.
        sequence: Contact sequence.
        com_height: CoM height above the contacts [m].
        dt: Knot spacing [s].
    """
    starts = sequence.start_times
    centres = []
    for phase in sequence.phases:
        feet = [c.position_world for c in phase.contacts if c.effector in robot.frame_ids]
        centres.append(np.mean(feet, axis=0) + np.array([0.0, 0.0, com_height]))
    # Waypoints: the CoM sits on the single-support centre during single support;
    # multi-contact phases move it from the previous single-support centre to the next.
    single = [len(p.contacts) == 1 for p in sequence.phases]
    times = np.arange(0.0, sequence.duration + 1e-9, dt)
    com = np.zeros((len(times), 3))
    com_velocity = np.zeros_like(com)
    com_acceleration = np.zeros_like(com)
    for k, t in enumerate(times):
        index = sequence.phase_index_at(min(t, sequence.duration - 1e-9))
        if single[index]:
            com[k] = centres[index]
            continue
        before = next((centres[i] for i in range(index - 1, -1, -1) if single[i]), centres[index])
        after = next((centres[i] for i in range(index + 1, len(centres)) if single[i]), centres[index])
        if index == 0:
            before = centres[0]
        if index == len(centres) - 1:
            after = centres[-1]
        duration = sequence.phases[index].duration
        s, ds, dds = _min_jerk((t - starts[index]) / duration)
        com[k] = before + s * (after - before)
        com_velocity[k] = ds * (after - before) / duration
        com_acceleration[k] = dds * (after - before) / duration**2
    forces = {name: np.zeros((len(times), len(e.points_in_contact_frame), 3))
              for name, e in robot.config.effectors.items()}
    for k, t in enumerate(times):
        phase = sequence.phase_at(min(t, sequence.duration - 1e-9))
        total = robot.mass * (com_acceleration[k] - GRAVITY)
        points, owners = [], []
        for patch in phase.contacts:
            if patch.effector not in robot.frame_ids:
                continue
            local = robot.config.effectors[patch.effector].points_in_contact_frame
            points.append(local @ patch.rotation_world.T + patch.position_world)
            owners.append((patch.effector, len(local)))
        points_world = np.concatenate(points)
        ground = points_world[:, 2].mean()
        cop = com[k, :2] - (com[k, 2] - ground) * total[:2] / total[2]
        constraints = np.vstack([np.ones(len(points_world)), points_world[:, 0], points_world[:, 1]])
        weights = np.linalg.lstsq(constraints, np.array([1.0, cop[0], cop[1]]), rcond=None)[0]
        offset = 0
        for name, n in owners:
            forces[name][k] = np.outer(weights[offset:offset + n], total)
            offset += n
    zeros = np.zeros_like(com)
    return CentroidalTrajectory(times, com, com_velocity, com_acceleration, zeros, zeros.copy(), forces,
                                robot.mass, sequence.plan_id)


def com_height_of(robot: RobotModel, q: np.ndarray, effectors: tuple[str, ...]) -> float:
    """CoM height of ``q`` above the mean height of ``effectors`` [m]."""
    feet = np.mean([robot.transform_effector_to_world(q, e)[2, 3] for e in effectors])
    return float(robot.com(q)[2] - feet)
