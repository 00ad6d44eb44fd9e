"""Contact patches, phases and sequences (paper Sec. II-A), ROS-free.

A contact sequence is a list of phases; each phase has a duration [s] and the
set of effectors in contact with their placements in the world frame. Phases
start at ``t = 0`` and follow each other without gaps.

Which contacts are active at a time: one rule, :meth:`ContactSequence.phase_index_at`,
for every part of the pipeline (OCP grid, messages, IK, recorder, viewers).
The phase start times are computed once per sequence (correctly rounded
partial sums, :attr:`ContactSequence.start_times`) and a time within
:data:`PHASE_TIME_TOLERANCE` of a start belongs to the phase that starts
there: a landing contact is active from its touch-down time on, a lifting
contact is no longer active at its lift-off time. The tolerance absorbs what
a float cumulative sum or a nanosecond stamp does to a boundary (durations
[0.1] * 82 sum to 8.200000000000001, the tick at 8.2 is the touch-down).
Shooting nodes do not use times at all: the OCP assigns each node its phase
index (:class:`~centroidal_lpg.ocp.grid.ShootingGrid`) and the trajectories
and messages carry that index.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Iterable, Sequence

import numpy as np

from .exceptions import PlanError

QUATERNION_TOLERANCE = 1e-3
"""Largest accepted | ||q|| - 1 | of a placement quaternion."""

PHASE_TIME_TOLERANCE = 1e-6
"""A time this close [s] to a phase start belongs to the phase that starts
there. Far above float rounding of sums of durations (1e-15 s) and of
nanosecond message stamps (5e-10 s), far below any phase (validated plans
have phases of milliseconds at least, the OCP merges pieces under 1 ms)."""


def boundary_index(starts: Sequence[float], time: float) -> int:
    """Index of the last of the sorted ``starts`` [s] at or before ``time``
    [s], a start within :data:`PHASE_TIME_TOLERANCE` after it counting as
    reached; -1 before the first. The one boundary comparison of the
    pipeline (phases here, contact intervals in ``wb_ik.swing``)."""
    return bisect.bisect_right(starts, time + PHASE_TIME_TOLERANCE) - 1


def before_boundary(time: float, boundary: float) -> bool:
    """``time`` [s] is before ``boundary`` [s] by the rule of :func:`boundary_index`
    (a time within the tolerance of the boundary is at it, not before)."""
    return time + PHASE_TIME_TOLERANCE < boundary


def rotation_from_quaternion(qx: float, qy: float, qz: float, qw: float) -> np.ndarray:
    """Rotation matrix of a unit quaternion (x, y, z, w), Hamilton convention."""
    x, y, z, w = qx, qy, qz, qw
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def quaternion_from_rotation(rotation: np.ndarray) -> np.ndarray:
    """Unit quaternion (x, y, z, w) with w >= 0 of a rotation matrix."""
    r = np.asarray(rotation, dtype=float)
    trace = r[0, 0] + r[1, 1] + r[2, 2]
    if trace > 0:
        s = 2.0 * math.sqrt(trace + 1.0)
        q = [(r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, 0.25 * s]
    elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
        s = 2.0 * math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])
        q = [0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s, (r[2, 1] - r[1, 2]) / s]
    elif r[1, 1] > r[2, 2]:
        s = 2.0 * math.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2])
        q = [(r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s, (r[0, 2] - r[2, 0]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1])
        q = [(r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s, (r[1, 0] - r[0, 1]) / s]
    quat = np.array(q)
    quat /= np.linalg.norm(quat)
    return quat if quat[3] >= 0 else -quat


def rotation_from_rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Rotation R = Rz(yaw) Ry(pitch) Rx(roll) (REP-103 fixed-axis convention)."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


@dataclass(frozen=True)
class ContactPatch:
    """One effector in contact.

    Attributes:
        effector: Effector name from the robot config (e.g. ``left_sole``).
        position_world: Origin of the contact frame in the world [m], shape (3,).
        rotation_world: Rotation contact frame -> world, shape (3, 3); its z
            axis is the contact normal, pointing out of the environment.
        friction_coefficient: Coulomb friction coefficient mu [-]; 0 means
            the robot's default.
    """

    effector: str
    position_world: np.ndarray
    rotation_world: np.ndarray = field(default_factory=lambda: np.eye(3))
    friction_coefficient: float = 0.0

    @property
    def normal_world(self) -> np.ndarray:
        """Contact normal in the world frame, shape (3,)."""
        return np.asarray(self.rotation_world)[:, 2]

    @property
    def transform_contact_to_world(self) -> np.ndarray:
        """Homogeneous transform contact frame -> world, shape (4, 4)."""
        transform = np.eye(4)
        transform[:3, :3] = self.rotation_world
        transform[:3, 3] = self.position_world
        return transform

    def points_world(self, points_local: np.ndarray) -> np.ndarray:
        """World positions [m] of points given in the contact frame, shape (P, 3)."""
        return np.asarray(points_local) @ np.asarray(self.rotation_world).T + self.position_world

    def with_default_friction(self, mu: float) -> "ContactPatch":
        """Copy with ``friction_coefficient`` set to ``mu`` where it is 0."""
        if self.friction_coefficient > 0.0:
            return self
        return replace(self, friction_coefficient=mu)


@dataclass(frozen=True)
class ContactPhase:
    """A time interval with a fixed set of contacts.

    Attributes:
        duration: Phase length [s].
        contacts: Contacts active during the whole phase.
    """

    duration: float
    contacts: tuple[ContactPatch, ...]

    @property
    def effectors(self) -> tuple[str, ...]:
        """Names of the effectors in contact."""
        return tuple(contact.effector for contact in self.contacts)

    def contact(self, effector: str) -> ContactPatch | None:
        """The patch of ``effector`` in this phase, or None."""
        for patch in self.contacts:
            if patch.effector == effector:
                return patch
        return None


@dataclass(frozen=True)
class ContactSequence:
    """A validated, timed contact sequence.

    Attributes:
        robot: Robot name (a file ``config/robots/<robot>.yaml``).
        phases: Phases in time order, the first starting at t = 0.
        plan_id: Identifier carried through every output of the pipeline.
    """

    robot: str
    phases: tuple[ContactPhase, ...]
    plan_id: int = 0

    @cached_property
    def _starts(self) -> tuple[float, ...]:
        # correctly rounded partial sums: every consumer sees the same boundaries,
        # whatever order it would have summed in
        durations = [p.duration for p in self.phases]
        return tuple(math.fsum(durations[:i]) for i in range(len(durations)))

    @property
    def start_times(self) -> np.ndarray:
        """Start time of each phase [s], shape (S,), computed once."""
        return np.array(self._starts)

    @property
    def end_times(self) -> np.ndarray:
        """End time of each phase [s], shape (S,): the next phase's start, the
        sequence's duration for the last (the same floats, not recomputed)."""
        return np.append(self._starts[1:], self.duration)

    @cached_property
    def duration(self) -> float:
        """Total duration [s] (a correctly rounded sum)."""
        return math.fsum(p.duration for p in self.phases)

    @property
    def effectors(self) -> tuple[str, ...]:
        """Every effector that is in contact at some time, in first-use order."""
        names: list[str] = []
        for phase in self.phases:
            for name in phase.effectors:
                if name not in names:
                    names.append(name)
        return tuple(names)

    def phase_index_at(self, time: float) -> int:
        """Index of the phase active at ``time`` [s], clamped to the sequence.

        A time at a phase start (within :data:`PHASE_TIME_TOLERANCE`) belongs
        to the phase that starts there.
        """
        return min(max(boundary_index(self._starts, time), 0), len(self.phases) - 1)

    def phase_at(self, time: float) -> ContactPhase:
        """Phase active at ``time`` [s] (the last one after the end), by
        :meth:`phase_index_at`."""
        return self.phases[self.phase_index_at(time)]

    @cached_property
    def touchdown_times(self) -> tuple[dict[str, float], ...]:
        """Per phase, per effector in contact, the start [s] of the contact it
        holds: the start of the earliest phase of the run of consecutive
        phases with this effector on the same placement. Effectors of phase 0
        count as in contact from t = 0 (the robot starts standing on them)."""
        result: list[dict[str, float]] = []
        for index, phase in enumerate(self.phases):
            previous = result[-1] if result else {}
            since = {}
            for patch in phase.contacts:
                before = self.phases[index - 1].contact(patch.effector) if index > 0 else None
                held = before is not None and np.array_equal(before.position_world, patch.position_world) \
                    and np.array_equal(before.rotation_world, patch.rotation_world)
                since[patch.effector] = previous[patch.effector] if held else self._starts[index]
            result.append(since)
        return tuple(result)

    def landing_fractions(self, phase_index: int, time: float, ramp_s: float) -> dict[str, float]:
        """Effectors of phase ``phase_index`` still ramping in at ``time`` [s]
        and their load fraction rho = (time - touch-down) / ``ramp_s`` in
        [0, 1) (the OCP's landing ramp). Empty without a ramp (``ramp_s`` <= 0);
        the effectors of phase 0 never ramp."""
        if ramp_s <= 0.0:
            return {}
        fractions = {}
        for name, since in self.touchdown_times[phase_index].items():
            if phase_index == 0 or since == 0.0:
                continue
            elapsed = time - since
            if elapsed < ramp_s - PHASE_TIME_TOLERANCE:
                fractions[name] = min(max(elapsed / ramp_s, 0.0), 1.0)
        return fractions


@dataclass(frozen=True)
class ReachLimits:
    """Coarse kinematic limits used to reject plans the robot cannot reach.

    Attributes:
        max_contact_separation: Largest distance between two simultaneous
            contacts [m].
        max_step_length: Largest displacement of one effector between two of
            its consecutive placements [m].
        max_phases: Largest number of phases in a plan.
    """

    max_contact_separation: float = 2.0
    max_step_length: float = 1.5
    max_phases: int = 500


def _check_finite(values: Iterable[float], reason_field: str, phase: int | None) -> None:
    array = np.asarray(list(values), dtype=float)
    if not np.all(np.isfinite(array)):
        raise PlanError("non_finite", f"value is not finite: {array.tolist()}",
                        phase=phase, field=reason_field)


def validate_sequence(sequence: ContactSequence, effector_names: Sequence[str],
                      limits: ReachLimits, default_friction: float) -> ContactSequence:
    """Check a sequence and fill default frictions.

    Args:
        sequence: Sequence to check.
        effector_names: Effectors the robot has.
        limits: Reachability limits of the robot.
        default_friction: Friction used where a patch says 0.

    Returns:
        The sequence with every friction coefficient set.

    Raises:
        PlanError: With the phase, the field and the reason of the first
            problem found.
    """
    if not sequence.phases:
        raise PlanError("empty_plan", "the plan has no phase")
    if len(sequence.phases) > limits.max_phases:
        raise PlanError("too_many_phases",
                        f"{len(sequence.phases)} phases, at most {limits.max_phases} accepted")
    phases: list[ContactPhase] = []
    last_position: dict[str, np.ndarray] = {}
    for index, phase in enumerate(sequence.phases):
        _check_finite([phase.duration], "duration", index)
        if phase.duration <= 0.0:
            raise PlanError("bad_duration", f"duration must be > 0 s, got {phase.duration}",
                            phase=index, field="duration")
        if not phase.contacts:
            raise PlanError("no_contact", "a phase needs at least one contact (no flight phases)",
                            phase=index, field="contacts")
        seen: set[str] = set()
        patches = []
        for k, patch in enumerate(phase.contacts):
            where = f"contacts[{k}]"
            if patch.effector not in effector_names:
                raise PlanError("unknown_effector",
                                f"unknown effector '{patch.effector}'; this robot has "
                                f"{', '.join(effector_names)}", phase=index, field=where + ".effector")
            if patch.effector in seen:
                raise PlanError("duplicate_effector", f"effector '{patch.effector}' listed twice",
                                phase=index, field=where + ".effector")
            seen.add(patch.effector)
            _check_finite(np.ravel(patch.position_world), where + ".placement.position", index)
            _check_finite(np.ravel(patch.rotation_world), where + ".placement.orientation", index)
            _check_finite([patch.friction_coefficient], where + ".friction_coefficient", index)
            rotation = np.asarray(patch.rotation_world)
            if np.abs(rotation.T @ rotation - np.eye(3)).max() > 10 * QUATERNION_TOLERANCE:
                raise PlanError("bad_quaternion", "orientation is not a rotation",
                                phase=index, field=where + ".placement.orientation")
            if patch.friction_coefficient < 0.0:
                raise PlanError("bad_friction",
                                f"friction coefficient must be >= 0, got {patch.friction_coefficient}",
                                phase=index, field=where + ".friction_coefficient")
            previous = last_position.get(patch.effector)
            step = 0.0 if previous is None else float(np.linalg.norm(patch.position_world - previous))
            if step > limits.max_step_length:
                raise PlanError("unreachable",
                                f"'{patch.effector}' moves {step:.2f} m from its previous placement, "
                                f"more than the robot's {limits.max_step_length:.2f} m",
                                phase=index, field=where + ".placement.position")
            patches.append(patch.with_default_friction(default_friction))
        positions = np.array([p.position_world for p in patches])
        separation = np.max(np.linalg.norm(positions[:, None] - positions[None], axis=-1))
        if separation > limits.max_contact_separation:
            raise PlanError("unreachable",
                            f"contacts are {separation:.2f} m apart, more than the robot's "
                            f"{limits.max_contact_separation:.2f} m", phase=index, field="contacts")
        for patch in patches:
            last_position[patch.effector] = np.asarray(patch.position_world, dtype=float)
        phases.append(ContactPhase(float(phase.duration), tuple(patches)))
    return ContactSequence(sequence.robot, tuple(phases), sequence.plan_id)


@dataclass(frozen=True)
class Step:
    """One step of the compact footstep form.

    Attributes:
        effector: Effector that moves.
        patch: Its new contact, or None to break the contact for good.
        swing_duration: Length of the phase without this effector [s].
        support_duration: Length of the phase after the touch-down [s].
    """

    effector: str
    patch: ContactPatch | None
    swing_duration: float
    support_duration: float


def expand_steps(robot: str, initial_contacts: Sequence[ContactPatch], steps: Sequence[Step],
                 initial_duration: float, final_duration: float,
                 plan_id: int = 0) -> ContactSequence:
    """Expand the compact footstep form into explicit phases.

    The sequence starts with every initial contact for ``initial_duration``.
    Each step then adds a swing phase (every current contact but the moving
    effector; an effector not yet in contact just keeps the current set) and,
    when it makes a contact, a support phase with the new placement. The
    last support phase is lengthened to ``final_duration``.
    """
    current: dict[str, ContactPatch] = {p.effector: p for p in initial_contacts}
    phases = [ContactPhase(initial_duration, tuple(current.values()))]
    for step in steps:
        current.pop(step.effector, None)
        phases.append(ContactPhase(step.swing_duration, tuple(current.values())))
        if step.patch is not None:
            current[step.effector] = step.patch
            phases.append(ContactPhase(step.support_duration, tuple(current.values())))
    last = phases[-1]
    phases[-1] = ContactPhase(max(last.duration, final_duration), last.contacts)
    return ContactSequence(robot, tuple(phases), plan_id)
