"""Plan admission: what a running suite accepts, and when a plan starts (ROS-free).

:func:`~centroidal_lpg.contacts.validate_sequence` checks that a sequence is
well formed for a robot. A suite that is already running needs more before
it lets a plan replace the one being executed; :func:`admit` adds:

* durations: every phase at least ``min_phase_duration``, the whole plan
  finite and at most ``max_plan_duration``;
* contact normals that can carry load: a sole tilted at most
  ``max_sole_tilt`` from vertical, a point contact (hand) not facing down;
* friction coefficients within ``friction_range`` (a physical range);
* contact switches the receding horizon can resolve: no window of the
  horizon's length holds more phase switches than it has shooting intervals;
* the cones the OCP builds for each phase (the wrench formulation's CWC and
  the exact cones of the force distribution) can be built;
* the bridging rule (:func:`bridge`): a plan starts where the robot stands.

Bridging rule. A plan asks to start at ``t0`` (the moment it is accepted
plus the start delay, or its own stamp if later). Where a plan is running
(or has run: the robot stands on its last contacts), the new plan starts at
the first time ``T >= t0`` at which the running plan has exactly the new
plan's first-phase effectors in contact and none of its effectors in the
air; each first-phase contact must then be within ``stance_position_tolerance``
[m] and ``stance_rotation_tolerance`` [rad] of the running plan's contact of
the same effector at ``T``. Otherwise the plan is refused
(``stance_mismatch``). Before any plan has run, the robot is placed on the
first plan's first phase.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .contacts import ContactPhase, ContactSequence, validate_sequence
from .cwc import PAPER_ALPHA, ExactCwc, build_quadratic_cwc
from .exceptions import PlanError
from .ocp.grid import MIN_PIECE
from .ocp.settings import TUNED_ALPHA
from .robot import RobotConfig


@dataclass(frozen=True)
class AdmissionLimits:
    """What a running suite accepts from a plan.

    Attributes:
        max_message_bytes: Largest serialized ContactPlan [bytes].
        max_phases: Most phases (explicit form) or steps (compact form).
        max_patches: Most contact patches in one phase or in ``start``.
        max_string_length: Longest string field (robot, effector, frame) [characters].
        min_phase_duration: Shortest phase [s] (one shooting interval at
            10 intervals per second).
        max_plan_duration: Longest plan [s].
        friction_range: Accepted friction coefficients (low, high) [-].
        max_sole_tilt: Largest angle between a sole's normal and the vertical [rad].
        max_point_tilt: The same for point contacts (hands) [rad]: pi / 2
            lets a hand push on a wall, never from below.
        stance_position_tolerance: Largest distance between a first-phase
            contact and the robot's contact of that effector [m].
        stance_rotation_tolerance: Largest rotation between them [rad].
    """

    max_message_bytes: int = 1 << 20
    max_phases: int = 500
    max_patches: int = 16
    max_string_length: int = 64
    min_phase_duration: float = 0.1
    max_plan_duration: float = 3600.0
    friction_range: tuple[float, float] = (0.05, 1.5)
    max_sole_tilt: float = math.radians(50.0)
    max_point_tilt: float = math.pi / 2
    stance_position_tolerance: float = 0.02
    stance_rotation_tolerance: float = 0.1


@dataclass(frozen=True)
class RunningPlan:
    """The plan the suite executes (or executed last).

    Attributes:
        sequence: Its validated sequence.
        start_s: Absolute time of its start [s].
    """

    sequence: ContactSequence
    start_s: float


def check_durations(sequence: ContactSequence, limits: AdmissionLimits) -> None:
    """Every phase long enough, the plan finite and not too long.

    Raises:
        PlanError: ``short_duration`` (phase, ``duration``) or ``bad_duration``.
    """
    for index, phase in enumerate(sequence.phases):
        if phase.duration < limits.min_phase_duration:
            raise PlanError("short_duration", f"{phase.duration:.3g} s is shorter than the "
                            f"{limits.min_phase_duration:g} s a phase needs", phase=index, field="duration")
    total = float(np.sum([p.duration for p in sequence.phases]))  # inf on overflow (fsum raises)
    if not (math.isfinite(total) and total <= limits.max_plan_duration):
        raise PlanError("bad_duration", f"the plan lasts {total:.6g} s, more than the "
                        f"{limits.max_plan_duration:g} s accepted", field="duration")


def check_contacts(sequence: ContactSequence, robot: RobotConfig, limits: AdmissionLimits) -> None:
    """Normals that can carry load and physical friction coefficients
    (after the robot's default has filled the zeros).

    Raises:
        PlanError: ``bad_normal`` or ``bad_friction`` with phase and field.
    """
    low, high = limits.friction_range
    for index, phase in enumerate(sequence.phases):
        for k, patch in enumerate(phase.contacts):
            where = f"contacts[{k}]"
            planar = robot.effectors[patch.effector].kind == "planar"
            limit = limits.max_sole_tilt if planar else limits.max_point_tilt
            tilt = math.acos(float(np.clip(patch.normal_world[2], -1.0, 1.0)))
            if tilt > limit + 1e-9:
                raise PlanError("bad_normal", f"the contact normal of '{patch.effector}' is "
                                f"{math.degrees(tilt):.1f} deg from vertical (at most "
                                f"{math.degrees(limit):.0f} deg for a {'sole' if planar else 'point contact'}): "
                                "it cannot carry the robot's weight", phase=index,
                                field=where + ".placement.orientation")
            if not low <= patch.friction_coefficient <= high:
                raise PlanError("bad_friction", f"friction coefficient {patch.friction_coefficient:.6g} is "
                                f"outside the physical range [{low:g}, {high:g}]", phase=index,
                                field=where + ".friction_coefficient")


def max_window_pieces(sequence: ContactSequence, horizon_s: float) -> int:
    """Most pieces (phase parts) any window of ``horizon_s`` [s] cuts the
    sequence into, as :func:`~centroidal_lpg.ocp.grid.build_grid` counts them."""
    # every phase end cuts the grid, the plan's own end too (the at-rest tail follows)
    ends = sequence.end_times  # the boundaries build_grid cuts at
    # the worst window starts just before a switch
    inside = np.searchsorted(ends, ends + horizon_s - MIN_PIECE, side="left") - np.arange(len(ends))
    return int(inside.max()) + 1


def check_switches(sequence: ContactSequence, horizon_s: float, intervals: int) -> None:
    """No window of the horizon holds more pieces than shooting intervals.

    Raises:
        PlanError: ``too_many_switches``.
    """
    pieces = max_window_pieces(sequence, horizon_s)
    if pieces > intervals:
        raise PlanError("too_many_switches", f"a {horizon_s:g} s window of the plan holds {pieces} phases, "
                        f"more than the receding horizon's {intervals} shooting intervals", field="phases")


def _air(sequence: ContactSequence, index: int) -> set[str]:
    """Effectors of ``sequence`` between a lift-off and a touch-down in phase ``index``."""
    before = {name for phase in sequence.phases[:index] for name in phase.effectors}
    after = {name for phase in sequence.phases[index + 1:] for name in phase.effectors}
    return (before & after) - set(sequence.phases[index].effectors)


def _rotation_angle(a: np.ndarray, b: np.ndarray) -> float:
    cosine = (np.trace(np.asarray(a).T @ np.asarray(b)) - 1.0) / 2.0
    return math.acos(float(np.clip(cosine, -1.0, 1.0)))


def bridge(running: RunningPlan | None, sequence: ContactSequence, t0: float,
           limits: AdmissionLimits) -> float:
    """When ``sequence`` can start: the bridging rule of the module docstring.

    Args:
        running: The plan being (or last) executed; None before any plan.
        sequence: The new, validated plan.
        t0: Earliest start [s] (absolute).
        limits: Tolerances.

    Returns:
        The start time T >= t0 [s] (absolute).

    Raises:
        PlanError: ``stance_mismatch``, naming the first contact that does not match.
    """
    if running is None:
        return t0
    old, start = running.sequence, running.start_s
    wanted = set(sequence.phases[0].effectors)
    local = t0 - start
    starts = old.start_times
    begin = old.phase_index_at(max(local, 0.0)) if local < old.duration else len(old.phases) - 1
    for index in range(begin, len(old.phases)):
        phase = old.phases[index]
        if set(phase.effectors) == wanted and not _air(old, index):
            when = max(t0, start + float(starts[index]))
            _check_stance(phase, sequence.phases[0], when, limits)
            return when
    raise PlanError("stance_mismatch", f"the robot never stands on exactly {sorted(wanted)} with no foot in "
                    f"the air after t = {t0:.3f} s (plan {old.plan_id} ends on "
                    f"{sorted(old.phases[-1].effectors)})", phase=0, field="contacts")


def _check_stance(stance: ContactPhase, first: ContactPhase, when: float, limits: AdmissionLimits) -> None:
    for k, patch in enumerate(first.contacts):
        current = stance.contact(patch.effector)
        distance = float(np.linalg.norm(np.asarray(patch.position_world) - current.position_world))
        angle = _rotation_angle(patch.rotation_world, current.rotation_world)
        if distance > limits.stance_position_tolerance or angle > limits.stance_rotation_tolerance:
            where = np.round(np.asarray(current.position_world, dtype=float), 3).tolist()
            raise PlanError("stance_mismatch", f"'{patch.effector}' starts {distance:.3f} m and "
                            f"{math.degrees(angle):.1f} deg from where the robot has it at t = {when:.3f} s "
                            f"({where}; tolerance {limits.stance_position_tolerance:g} m, "
                            f"{math.degrees(limits.stance_rotation_tolerance):.1f} deg)",
                            phase=0, field=f"contacts[{k}].placement")


class ConeCheck:
    """The cones the wrench formulation builds for each phase (its quadratic
    CWC and the exact cone of its force distribution), built once per set of
    contacts: a phase whose cones cannot be built is refused before it
    reaches the OCP.

    Args:
        robot: Robot config (contact points of each effector).
        alpha: The OCP's CWC inner scaling (a number, or ``tuned``: the
            paper's 0.3, where the tuning starts).
    """

    def __init__(self, robot: RobotConfig, alpha: float | str) -> None:
        self.robot = robot
        self.alpha = PAPER_ALPHA if alpha == TUNED_ALPHA else float(alpha)
        self._built: set[bytes] = set()

    def __call__(self, sequence: ContactSequence) -> None:
        for index, phase in enumerate(sequence.phases):
            points, normals, mus = [], [], []
            for patch in phase.contacts:
                local = self.robot.effectors[patch.effector].points_in_contact_frame
                points.append(patch.points_world(local))
                normals.append(np.tile(patch.normal_world, (len(local), 1)))
                mus.append(np.full(len(local), patch.friction_coefficient))
            points, normals, mus = np.vstack(points), np.vstack(normals), np.concatenate(mus)
            key = points.tobytes() + normals.tobytes() + mus.tobytes()
            if key in self._built:
                continue
            reference = points.mean(axis=0)
            try:
                build_quadratic_cwc(points, normals, mus, alpha=self.alpha, reference_point=reference)
                ExactCwc.from_arrays(points, normals, mus, reference_point=reference)
            except Exception as error:  # noqa: BLE001  (whatever the cone code raises, the plan is refused)
                raise PlanError("ocp_prepare_failed", f"the contact wrench cone of this phase cannot be built: "
                                f"{error}", phase=index, field="contacts") from None
            if len(self._built) > 4096:
                self._built.clear()
            self._built.add(key)


def admit(sequence: ContactSequence, robot: RobotConfig, limits: AdmissionLimits, horizon_s: float,
          intervals: int, check_cones: ConeCheck | None = None) -> ContactSequence:
    """Every check of a running suite but the bridging rule.

    Args:
        sequence: Unvalidated sequence (as converted from a message or YAML).
        robot: The running robot's config.
        limits: Admission limits.
        horizon_s: The receding horizon [s].
        intervals: Its shooting intervals.
        check_cones: The wrench formulation's cone check (None: forces,
            whose Lorentz cones always exist).

    Returns:
        The validated sequence, every friction coefficient filled.

    Raises:
        PlanError: The first problem found, with phase and field.
    """
    sequence = validate_sequence(sequence, tuple(robot.effectors), robot.reach, robot.default_friction)
    check_durations(sequence, limits)
    check_contacts(sequence, robot, limits)
    check_switches(sequence, horizon_s, intervals)
    if check_cones is not None:
        check_cones(sequence)
    return sequence
