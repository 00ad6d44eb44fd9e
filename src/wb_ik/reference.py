"""A simple centroidal reference for a contact sequence, without the OCP.

During each phase the CoM moves, with a minimum-jerk polynomial, to above
the centroid of the supports the phase shares with the next one (the soles
if any are among them, else every shared contact): it is over the stance
foot before a swing starts and stays there during it. Its height is the
robot's reference CoM height above the lowest of the phase's supports. The angular momentum is zero and the contact
point forces are the least-norm ones whose wrench about the CoM is
``(m (d2c/dt2 - g), 0)`` (consistent with the centroidal dynamics; friction
and unilaterality are not imposed). It is quasi-static, not an optimal plan
(use phases long enough for it): it exercises and benchmarks the IK and the
robots' kinematics independently of the LPG.
"""

from __future__ import annotations

import numpy as np

from centroidal_lpg.contacts import ContactPatch, ContactPhase, ContactSequence
from centroidal_lpg.robot import RobotModel
from centroidal_lpg.trajectory import GRAVITY, CentroidalTrajectory

from .swing import min_jerk


def support_centroid(robot: RobotModel, patches: list[ContactPatch], com_height: float) -> np.ndarray:
    """Point ``com_height`` above the centroid of ``patches`` [m], shape (3,)
    (of the soles among them when there are any)."""
    effectors = robot.config.effectors
    planar = [p for p in patches if effectors[p.effector].kind == "planar"]
    centroid = np.mean([p.position_world for p in planar or patches], axis=0)
    return centroid + np.array([0.0, 0.0, com_height])


def shared_supports(phase: ContactPhase, following: ContactPhase | None) -> list[ContactPatch]:
    """Contacts of ``phase`` still in place in ``following`` (all of them for
    the last phase, or when none is shared)."""
    if following is None:
        return list(phase.contacts)
    shared = []
    for patch in phase.contacts:
        other = following.contact(patch.effector)
        if other is not None and np.allclose(other.position_world, patch.position_world):
            shared.append(patch)
    return shared or list(phase.contacts)


def reference_com_height(robot: RobotModel, effectors: list[str]) -> float:
    """CoM height of the reference posture above the mean of ``effectors`` [m]."""
    q = robot.q_reference
    return float(robot.com(q)[2] - np.mean([robot.transform_effector_to_world(q, e)[2, 3] for e in effectors]))


def quasi_static_reference(robot: RobotModel, sequence: ContactSequence, dt: float = 0.01,
                           com_height: float | None = None) -> CentroidalTrajectory:
    """Minimum-jerk CoM between the phases' shared supports, L = 0.

    Args:
        robot: The robot (mass, effectors, reference CoM height).
        sequence: Contact sequence.
        dt: Knot spacing [s].
        com_height: CoM height above the supports [m]; default the reference
            posture's above the first phase's supports.

    Returns:
        Trajectory on ``[0, sequence.duration]`` with knots every ``dt``.
    """
    effectors = robot.config.effectors
    if com_height is None:
        first = sequence.phases[0]
        planar = [p.effector for p in first.contacts if effectors[p.effector].kind == "planar"]
        com_height = reference_com_height(robot, planar or list(first.effectors))
    phases = sequence.phases
    waypoint_times = np.concatenate([sequence.start_times, [sequence.duration]])
    waypoints = [support_centroid(robot, list(phases[0].contacts), com_height)]
    for k, phase in enumerate(phases):
        waypoint = support_centroid(robot, shared_supports(phase, phases[k + 1] if k + 1 < len(phases) else None),
                                    com_height)
        # Height above the phase's lowest support: over the upper step of a stair, a CoM as high
        # above the upper foot as on flat ground would stretch the lower leg straight.
        waypoint[2] = min(p.position_world[2] for p in phase.contacts) + com_height
        waypoints.append(waypoint)
    waypoints = np.array(waypoints)
    count = int(np.floor(sequence.duration / dt + 1e-9)) + 1
    times = np.minimum(dt * np.arange(count), sequence.duration)
    if times[-1] < sequence.duration:
        times = np.append(times, sequence.duration)
    com = np.zeros((len(times), 3))
    velocity = np.zeros_like(com)
    acceleration = np.zeros_like(com)
    for k, t in enumerate(times):
        j = int(np.clip(np.searchsorted(waypoint_times, t, side="right") - 1, 0, len(waypoint_times) - 2))
        span = waypoint_times[j + 1] - waypoint_times[j]
        s, ds, dds = min_jerk((t - waypoint_times[j]) / span)
        delta = waypoints[j + 1] - waypoints[j]
        com[k] = waypoints[j] + s * delta
        velocity[k] = ds / span * delta
        acceleration[k] = dds / span**2 * delta
    forces = {name: np.zeros((len(times), len(config.points_in_contact_frame), 3))
              for name, config in effectors.items() if name in sequence.effectors}
    for k, t in enumerate(times):
        phase = sequence.phase_at(t)
        distribution = contact_point_forces(robot, phase, com[k], robot.mass * (acceleration[k] - GRAVITY))
        for name, point_forces in distribution.items():
            forces[name][k] = point_forces
    zeros = np.zeros_like(com)
    return CentroidalTrajectory(times, com, velocity, acceleration, zeros, zeros.copy(), forces,
                                robot.mass, sequence.plan_id)


def contact_point_forces(robot: RobotModel, phase: ContactPhase, com: np.ndarray,
                         total_force: np.ndarray) -> dict[str, np.ndarray]:
    """Least-norm point forces [N] with total ``total_force`` and zero moment
    about ``com`` (least squares when that moment is not reachable).

    Returns:
        Per effector in contact, forces at its contact points, shape (P, 3).
    """
    effectors = robot.config.effectors
    points = []
    for patch in phase.contacts:
        local = effectors[patch.effector].points_in_contact_frame
        points.append(patch.position_world + local @ np.asarray(patch.rotation_world).T)
    stacked = np.concatenate(points)
    grasp = np.zeros((6, 3 * len(stacked)))
    for i, point in enumerate(stacked):
        r = point - com
        grasp[:3, 3 * i:3 * i + 3] = np.eye(3)
        grasp[3:, 3 * i:3 * i + 3] = [[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]]
    wrench = np.concatenate([total_force, np.zeros(3)])
    solution = np.linalg.lstsq(grasp, wrench, rcond=None)[0].reshape(-1, 3)
    result, start = {}, 0
    for patch, block in zip(phase.contacts, points):
        result[patch.effector] = solution[start:start + len(block)]
        start += len(block)
    return result
