"""Ground truth for several simultaneous contacts (paper Sec. III-C2, Fig. 5):
configurations that realise every contact placement at once, found by
projecting joint draws onto the contact constraints.

The paper sampled HRP-2 with an analytical IK; TALOS has none, so each draw
(joints drawn as for the single-effector proxies, ``JointSampling``; base
upright above the contacts) is projected
by damped Gauss-Newton on the stacked contact errors (6D for a planar sole,
3D for a point), then kept under the same rules as the single-effector
sampler (contact normals, upright base, no self-collision). The result is the
CoM distribution of the reachable set seen through this projection, not an
exactly uniform measure on the constraint manifold.
"""

from __future__ import annotations

import math
import multiprocessing
import time
from dataclasses import dataclass

import numpy as np

from centroidal_lpg.robot import load_robot

from .sampling import ContactRule, JointSampler, JointSampling, collision_checker, normal_angle, run_chunks


@dataclass(frozen=True)
class ContactSet:
    """Effectors in contact and their placements.

    Attributes:
        name: Label (e.g. ``2 contacts``).
        placements: transform_contact_to_world (4, 4) per effector.
    """

    name: str
    placements: dict[str, np.ndarray]


@dataclass(frozen=True)
class ProjectionSettings:
    """Settings of the projection onto the contacts.

    Attributes:
        max_iterations: Gauss-Newton iterations per draw.
        tolerance: Contact error norm accepted [m, rad].
        damping: Levenberg damping of the normal equations.
        max_base_tilt_deg: Largest base tilt from upright [deg].
    """

    max_iterations: int = 60
    tolerance: float = 1e-6
    damping: float = 1e-6
    max_base_tilt_deg: float = 30.0


@dataclass(frozen=True)
class JointSamples:
    """Configurations satisfying a contact set jointly.

    Attributes:
        contact_set: The contacts.
        configurations: Accepted q, shape (N, nq).
        com_world: Their CoM [m], shape (N, 3).
        attempts: Projections started.
        elapsed_s: Wall-clock time [s].
    """

    contact_set: ContactSet
    configurations: np.ndarray
    com_world: np.ndarray
    attempts: int
    elapsed_s: float


def contact_errors(robot, data, contact_set: ContactSet, rules: dict[str, ContactRule]) -> tuple[np.ndarray, np.ndarray]:
    """Stacked contact errors and their Jacobian at the placements in ``data``
    (joint Jacobians must be computed). Planar: log6(M_target⁻¹ M) with its
    local Jacobian; point: position error with the world-aligned Jacobian."""
    import pinocchio as pin

    errors, jacobians = [], []
    for name, target in contact_set.placements.items():
        frame_id = robot.frame_ids[name]
        placement = data.oMf[frame_id]
        if rules[name].axes == "frame":
            error_motion = pin.log6(pin.SE3(target).actInv(placement))
            jacobian = pin.Jlog6(pin.SE3(target).actInv(placement)) @ pin.getFrameJacobian(
                robot.model, data, frame_id, pin.ReferenceFrame.LOCAL)
            errors.append(error_motion.vector)
        else:
            jacobian = pin.getFrameJacobian(robot.model, data, frame_id,
                                            pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3]
            errors.append(placement.translation - target[:3, 3])
        jacobians.append(jacobian)
    return np.concatenate(errors), np.vstack(jacobians)


def project(robot, data, q: np.ndarray, contact_set: ContactSet, rules: dict[str, ContactRule],
            lower: np.ndarray, upper: np.ndarray, settings: ProjectionSettings) -> np.ndarray | None:
    """Damped Gauss-Newton from q onto the contacts, joints clipped to their
    range; None when it does not reach the tolerance."""
    import pinocchio as pin

    q = q.copy()
    for _ in range(settings.max_iterations):
        pin.computeJointJacobians(robot.model, data, q)
        pin.updateFramePlacements(robot.model, data)
        error, jacobian = contact_errors(robot, data, contact_set, rules)
        if np.linalg.norm(error) < settings.tolerance:
            return q
        step = -jacobian.T @ np.linalg.solve(jacobian @ jacobian.T + settings.damping * np.eye(len(error)), error)
        q = pin.integrate(robot.model, q, step)
        q[7:] = np.clip(q[7:], lower, upper)
    return None


def _joint_chunk(robot_name: str, contact_set: ContactSet, rules: dict[str, ContactRule], joints: JointSampling,
                 n_accept: int, seed: np.random.SeedSequence, settings: ProjectionSettings):
    import pinocchio as pin

    robot = load_robot(robot_name)
    checker = collision_checker(robot_name)
    data = robot.model.createData()
    rng = np.random.default_rng(seed)
    sampler = JointSampler(robot, joints)
    lower, upper = sampler.lower, sampler.upper
    # start the base where the reference posture has it relative to its contacts
    reference = robot.q_reference
    pin.framesForwardKinematics(robot.model, data, reference)
    reference_centre = np.mean([data.oMf[robot.frame_ids[n]].translation for n in contact_set.placements], axis=0)
    target_centre = np.mean([t[:3, 3] for t in contact_set.placements.values()], axis=0)
    start = reference.copy()
    start[:3] = reference[:3] - reference_centre + target_centre
    start[3:7] = [0, 0, 0, 1]
    max_tilt = math.radians(settings.max_base_tilt_deg)
    configurations, coms = [], []
    attempts = 0
    while len(coms) < n_accept:
        attempts += 1
        q = start.copy()
        q[7:] = sampler.draw(rng)
        q = project(robot, data, q, contact_set, rules, lower, upper, settings)
        if q is None:
            continue
        pin.framesForwardKinematics(robot.model, data, q)
        if math.acos(min(1.0, data.oMi[1].rotation[2, 2])) > max_tilt:
            continue
        if any(normal_angle(robot, data, rules[n]) > math.radians(rules[n].max_angle_deg)
               for n in contact_set.placements):
            continue
        if checker.collides(q):
            continue
        configurations.append(q)
        coms.append(pin.centerOfMass(robot.model, data, q, False).copy())
    return np.array(configurations), np.array(coms), attempts


def sample_joint_contacts(robot_name: str, contact_set: ContactSet, rules: dict[str, ContactRule],
                          n_samples: int, seed: np.random.SeedSequence, joints: JointSampling = JointSampling(),
                          settings: ProjectionSettings = ProjectionSettings(), processes: int | None = None,
                          chunk_size: int = 100, progress: bool = True) -> JointSamples:
    """Sample configurations realising ``contact_set`` jointly (chunked and
    seeded like :func:`proxy_learning.sampling.sample_effector`)."""
    sizes = [chunk_size] * (n_samples // chunk_size) + ([n_samples % chunk_size] if n_samples % chunk_size else [])
    tasks = [(robot_name, contact_set, rules, joints, size, child, settings)
             for size, child in zip(sizes, seed.spawn(len(sizes)))]
    processes = processes or multiprocessing.cpu_count()
    start = time.perf_counter()
    results = run_chunks(_joint_chunk, tasks, n_samples, f"joint {contact_set.name}", processes, progress)
    return JointSamples(contact_set, np.concatenate([r[0] for r in results]),
                        np.concatenate([r[1] for r in results]), sum(r[2] for r in results),
                        time.perf_counter() - start)
