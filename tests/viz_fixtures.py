"""A short seeded whole-body motion and its scene bag, for the viz tests
(no OCP or IK needed: the base slides along the plan, the joints swing)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from centroidal_lpg.contacts import ContactSequence
from centroidal_lpg.robot import RobotModel
from centroidal_lpg.trajectory import GRAVITY, CentroidalTrajectory
from centroidal_lpg.viz.markers import contact_points_world


def swinging_motion(robot: RobotModel, duration: float, rate: float = 50.0, seed: int = 0
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Times [s] (N,) and configurations (N, nq): base forward 0.3 m with a
    yaw of 0.2 rad, every joint on a seeded sinusoid of 0.15 rad."""
    rng = np.random.default_rng(seed)
    times = np.arange(0.0, duration + 1e-9, 1.0 / rate)
    phases = rng.uniform(0.0, 2 * np.pi, robot.model.nq - 7)
    q = np.tile(robot.q_reference, (len(times), 1))
    s = times / duration
    q[:, 0] += 0.3 * s
    yaw = 0.2 * s
    q[:, 3:7] = np.column_stack([np.zeros_like(yaw), np.zeros_like(yaw), np.sin(yaw / 2), np.cos(yaw / 2)])
    q[:, 7:] += 0.15 * np.sin(2 * np.pi * times[:, None] / duration + phases)
    return times, q


def reference_for(robot: RobotModel, sequence: ContactSequence, times: np.ndarray, q: np.ndarray
                  ) -> CentroidalTrajectory:
    """A centroidal reference 2 cm ahead of the realised CoM, the weight
    shared equally by the contact points in contact."""
    com = np.array([robot.com(q_t) for q_t in q]) + np.array([0.02, 0.0, 0.0])
    forces = {name: np.zeros((len(times), len(e.points_in_contact_frame), 3))
              for name, e in robot.config.effectors.items()}
    for k, t in enumerate(times):
        phase = sequence.phase_at(t)
        count = sum(len(contact_points_world(p, robot.config.effectors[p.effector])) for p in phase.contacts)
        for patch in phase.contacts:
            forces[patch.effector][k] = -robot.mass * GRAVITY / count
    zeros = np.zeros_like(com)
    return CentroidalTrajectory(times, com, zeros, zeros, zeros, zeros, forces, robot.mass, sequence.plan_id)


def write_test_bag(path: Path, robot: RobotModel, sequence: ContactSequence, duration: float,
                   terrain=(), rate: float = 50.0) -> tuple[Path, np.ndarray, np.ndarray]:
    """Write the motion's scene bag; returns (bag, times, q)."""
    from centroidal_lpg.viz.bag import write_motion_bag

    times, q = swinging_motion(robot, duration, rate)
    write_motion_bag(path, robot, sequence, times, q, reference_for(robot, sequence, times, q), terrain,
                     max_faces=200)
    return path, times, q
