"""TALOS contact sets used by the figure, the benchmark and the tests
(paper Fig. 8: 2, 3 and 4 contacts).

The robot stands in its reference posture (``half_sitting``): both soles
flat on the ground (4 corner points each, from ``config/robots/talos.yaml``)
and, for 3 and 4 contacts, the grippers (point contacts) where the posture
puts them, pushing on supports inclined at 45 degrees whose normals point
inwards and up (a handrail or a sloped wall on each side). Torques are taken
about the CoM, so ``w = (m (c_ddot - g), L_dot)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..robot import load_robot
from .rays import ContactSet, make_contact_set, wrench_map

GRAVITY = 9.81
"""Gravity [m/s^2]."""

GRIPPER_NORMALS = {"left_gripper": np.array([0.0, -1.0, 1.0]) / np.sqrt(2.0),
                   "right_gripper": np.array([0.0, 1.0, 1.0]) / np.sqrt(2.0)}
"""Normals of the supports the grippers push on (into the robot)."""

EFFECTORS_BY_CONTACTS = {2: ("left_sole", "right_sole"), 3: ("left_sole", "right_sole", "left_gripper"),
                         4: ("left_sole", "right_sole", "left_gripper", "right_gripper")}
"""Effectors in contact for each scenario of Fig. 8."""


@dataclass(frozen=True)
class Stance:
    """A TALOS contact set with the CoM and mass.

    Attributes:
        name: Human-readable label.
        effectors: Effectors in contact.
        contacts: Contact points / normals / friction, torques about the CoM.
        com_world: Centre of mass [m], shape (3,).
        mass: Robot mass [kg].
    """

    name: str
    effectors: tuple[str, ...]
    contacts: ContactSet
    com_world: np.ndarray
    mass: float

    @property
    def gravity_wrench(self) -> np.ndarray:
        """``(0, 0, m g, 0, 0, 0)``: the wrench of standing still [N, N m]."""
        return np.array([0.0, 0.0, self.mass * GRAVITY, 0.0, 0.0, 0.0])


def talos_stance(contacts: int, friction: float | None = None) -> Stance:
    """The TALOS stance with 2, 3 or 4 contacts (see module docstring).

    Args:
        contacts: 2 (feet), 3 (feet + left gripper) or 4 (feet + grippers).
        friction: Friction coefficient (default: the robot's).
    """
    if contacts not in EFFECTORS_BY_CONTACTS:
        raise ValueError(f"contacts must be 2, 3 or 4, got {contacts}")
    robot = load_robot("talos")
    q = robot.q_reference
    points, normals = [], []
    for effector in EFFECTORS_BY_CONTACTS[contacts]:
        transform_effector_to_world = robot.transform_effector_to_world(q, effector)
        rotation, origin = transform_effector_to_world[:3, :3], transform_effector_to_world[:3, 3]
        config = robot.config.effectors[effector]
        points_in_contact_frame = config.points_in_contact_frame
        points.append(origin + points_in_contact_frame @ rotation.T)
        normal = GRIPPER_NORMALS.get(effector, rotation[:, 2])
        normals.append(np.tile(normal, (len(points_in_contact_frame), 1)))
    com_world = robot.com(q)
    mu = robot.config.default_friction if friction is None else friction
    names = {2: "2 contacts (feet)", 3: "3 contacts (feet + left gripper)", 4: "4 contacts (feet + grippers)"}
    return Stance(names[contacts], EFFECTORS_BY_CONTACTS[contacts],
                  make_contact_set(np.vstack(points), np.vstack(normals), mu, com_world), com_world, robot.mass)


def talos_step_stance(height: float = 0.15, length: float = 0.3, friction: float | None = None) -> Stance:
    """Both feet, the left one on a stair step ``height`` [m] up and ``length``
    [m] ahead (non-coplanar contacts), torques about the posture's CoM raised
    by half the step."""
    flat = talos_stance(2, friction)
    offset = np.array([length, 0.0, height])
    points = flat.contacts.points_world.copy()
    points[:4] += offset  # the left sole's corners come first
    com_world = flat.com_world + 0.5 * offset
    contacts = make_contact_set(points, flat.contacts.normals_world, flat.contacts.mu, com_world)
    return Stance(f"2 contacts (step {100 * height:.0f} cm)", flat.effectors, contacts, com_world, flat.mass)


def two_point_contacts() -> ContactSet:
    """Two point contacts 0.2 m apart on flat ground, torques 0.8 m above: a
    set whose wrenches span only 5D (no torque about the line through them)."""
    return make_contact_set([[0.0, 0.0, 0.0], [0.2, 0.0, 0.0]], [[0.0, 0.0, 1.0]] * 2, 0.5, [0.1, 0.0, 0.8])


def loaded_unit_wrenches(contacts: ContactSet, rng: np.random.Generator, count: int,
                         unloaded: float = 0.3) -> np.ndarray:
    """Unit wrenches of random point forces in the cones, shape (<= count, 6).

    Each point carries a random load (exponential, zero with probability
    ``unloaded``) and a tangential part anywhere up to its cone's edge, so
    that the minimum-norm distributions of these wrenches have active cones
    (the least-norm forces often leave them). All-zero draws are dropped.
    """
    wrenches = []
    for _ in range(count):
        directions = rng.normal(size=(contacts.size, 3))
        normal_part = np.einsum("kj,kj->k", directions, contacts.normals_world)
        tangential = directions - normal_part[:, None] * contacts.normals_world
        tangential /= np.linalg.norm(tangential, axis=1, keepdims=True)
        load = rng.exponential(size=contacts.size) * (rng.uniform(size=contacts.size) < 1.0 - unloaded)
        forces = load[:, None] * (contacts.normals_world
                                  + rng.uniform(0, 1, (contacts.size, 1)) * contacts.mu[:, None] * tangential)
        wrenches.append(wrench_map(contacts) @ forces.ravel())
    wrenches = np.array(wrenches)
    wrenches = wrenches[np.linalg.norm(wrenches, axis=1) > 0]
    return wrenches / np.linalg.norm(wrenches, axis=1, keepdims=True)
