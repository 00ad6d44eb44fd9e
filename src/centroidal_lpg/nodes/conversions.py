"""Conversions between lpg_msgs messages and the ROS-free dataclasses.

Everything that turns a message into a dataclass checks what the dataclass
cannot express (quaternion norms, contact types) and raises
:class:`~centroidal_lpg.exceptions.PlanError` with the phase and the field,
so the contact_sequence node can report exactly what is wrong.
"""

from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np
from builtin_interfaces.msg import Time as TimeMsg
from geometry_msgs.msg import Point, Pose, Quaternion, Vector3
from lpg_msgs.msg import CentroidalState as CentroidalStateMsg
from lpg_msgs.msg import CentroidalTrajectory as CentroidalTrajectoryMsg
from lpg_msgs.msg import ContactForce, ContactPointForce, Footstep
from lpg_msgs.msg import ContactPatch as ContactPatchMsg
from lpg_msgs.msg import ContactPhase as ContactPhaseMsg
from lpg_msgs.msg import ContactPlan
from lpg_msgs.msg import ContactSequence as ContactSequenceMsg

from ..contacts import (QUATERNION_TOLERANCE, ContactPatch, ContactPhase, ContactSequence, Step,
                        expand_steps, quaternion_from_rotation, rotation_from_quaternion)
from ..admission import AdmissionLimits
from ..exceptions import PlanError
from ..robot import CONFIG_DIR, RobotConfig
from ..trajectory import CentroidalState, CentroidalTrajectory

_KIND_OF_TYPE = {ContactPatchMsg.TYPE_PLANAR: "planar", ContactPatchMsg.TYPE_POINT: "point"}


# --- time -----------------------------------------------------------------

def time_to_msg(seconds: float) -> TimeMsg:
    """builtin_interfaces/Time of ``seconds`` [s] (rounded to the nanosecond)."""
    nanoseconds = int(round(seconds * 1e9))
    return TimeMsg(sec=nanoseconds // 1_000_000_000, nanosec=nanoseconds % 1_000_000_000)


def time_from_msg(stamp: TimeMsg) -> float:
    """Seconds [s] of a builtin_interfaces/Time."""
    return stamp.sec + stamp.nanosec * 1e-9


def stamp_ns(stamp: TimeMsg) -> int:
    """Nanoseconds of a builtin_interfaces/Time."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


# --- geometry -------------------------------------------------------------

def point_msg(xyz: np.ndarray) -> Point:
    """geometry_msgs/Point of a (3,) array [m]."""
    return Point(x=float(xyz[0]), y=float(xyz[1]), z=float(xyz[2]))


def vector_msg(xyz: np.ndarray) -> Vector3:
    """geometry_msgs/Vector3 of a (3,) array."""
    return Vector3(x=float(xyz[0]), y=float(xyz[1]), z=float(xyz[2]))


def xyz_of(msg: Point | Vector3) -> np.ndarray:
    """(3,) array of a Point or Vector3."""
    return np.array([msg.x, msg.y, msg.z], dtype=float)


def pose_msg(position_world: np.ndarray, rotation_world: np.ndarray) -> Pose:
    """geometry_msgs/Pose of a position [m] and a rotation matrix."""
    qx, qy, qz, qw = quaternion_from_rotation(rotation_world)
    return Pose(position=point_msg(position_world),
                orientation=Quaternion(x=float(qx), y=float(qy), z=float(qz), w=float(qw)))


def _rotation_of(orientation: Quaternion, phase: int | None, where: str) -> np.ndarray:
    quat = np.array([orientation.x, orientation.y, orientation.z, orientation.w], dtype=float)
    if not np.all(np.isfinite(quat)):
        raise PlanError("non_finite", f"value is not finite: {quat.tolist()}", phase=phase, field=where)
    norm = float(np.linalg.norm(quat))
    if abs(norm - 1.0) > QUATERNION_TOLERANCE:
        raise PlanError("bad_quaternion",
                        f"quaternion (x, y, z, w) = {quat.tolist()} has norm {norm:.6g}, not 1",
                        phase=phase, field=where)
    return rotation_from_quaternion(*(quat / norm))


# --- contacts -------------------------------------------------------------

def patch_to_msg(patch: ContactPatch, contact_type: int = ContactPatchMsg.TYPE_ROBOT_DEFAULT) -> ContactPatchMsg:
    """ContactPatch message of a patch."""
    return ContactPatchMsg(effector=patch.effector,
                           placement=pose_msg(patch.position_world, patch.rotation_world),
                           friction_coefficient=float(patch.friction_coefficient),
                           contact_type=contact_type)


def patch_from_msg(msg: ContactPatchMsg | Footstep, robot: RobotConfig | None, phase: int | None,
                   where: str) -> ContactPatch:
    """Contact patch of a ContactPatch (or Footstep) message.

    Args:
        msg: The message.
        robot: Robot config to check the contact type against (None: no check).
        phase: Phase index for error reports (None for plan-wide fields).
        where: Field path of ``msg`` for error reports, e.g. ``phases[2].contacts[0]``.

    Raises:
        PlanError: Non-unit quaternion, or a contact type that contradicts the
            robot's config.
    """
    rotation = _rotation_of(msg.placement.orientation, phase, where + ".placement.orientation")
    contact_type = getattr(msg, "contact_type", ContactPatchMsg.TYPE_ROBOT_DEFAULT)
    if contact_type != ContactPatchMsg.TYPE_ROBOT_DEFAULT:
        kind = _KIND_OF_TYPE.get(contact_type)
        if kind is None:
            raise PlanError("bad_field", f"contact_type {contact_type} is not 0, 1 or 2",
                            phase=phase, field=where + ".contact_type")
        effector = robot.effectors.get(msg.effector) if robot is not None else None
        if effector is not None and effector.kind != kind:
            raise PlanError("bad_field", f"contact_type says {kind} but '{msg.effector}' is a "
                            f"{effector.kind} contact on {robot.name}", phase=phase,
                            field=where + ".contact_type")
    return ContactPatch(msg.effector, xyz_of(msg.placement.position), rotation,
                        float(msg.friction_coefficient))


def plan_from_msg(msg: ContactPlan, robot: RobotConfig, plan_id: int) -> ContactSequence:
    """Unvalidated contact sequence of a ContactPlan (explicit or compact form).

    The explicit form (``phases`` non-empty) is taken as is; otherwise
    ``start`` + ``steps`` are expanded by :func:`~centroidal_lpg.contacts.expand_steps`
    with the plan's default durations (a step's 0 duration means the default).
    Validate the result with :func:`~centroidal_lpg.contacts.validate_sequence`.

    Raises:
        PlanError: A field that cannot be converted (non-unit quaternion,
            contradicting contact type, both forms or none given).
    """
    if msg.phases:
        if msg.start or msg.steps:
            raise PlanError("bad_field", "give either phases (explicit form) or start + steps "
                            "(compact form), not both", field="steps" if msg.steps else "start")
        phases = []
        for index, phase in enumerate(msg.phases):
            contacts = tuple(patch_from_msg(c, robot, index, f"contacts[{k}]")
                             for k, c in enumerate(phase.contacts))
            phases.append(ContactPhase(float(phase.duration), contacts))
        return ContactSequence(robot.name, tuple(phases), plan_id)
    if not msg.start:
        if msg.steps:
            raise PlanError("bad_field", "the compact form needs the initial contacts in 'start'",
                            field="start")
        raise PlanError("empty_plan", "the plan has no phase (phases and start are both empty)")
    start = [patch_from_msg(c, robot, None, f"start[{k}]") for k, c in enumerate(msg.start)]
    steps = []
    for index, step in enumerate(msg.steps):
        where = f"steps[{index}]"
        patch = None if step.release else patch_from_msg(step, robot, None, where)
        swing = step.swing_duration if step.swing_duration != 0.0 else msg.swing_duration
        support = step.support_duration if step.support_duration != 0.0 else msg.support_duration
        steps.append(Step(step.effector, patch, float(swing), float(support)))
    return expand_steps(robot.name, start, steps, float(msg.initial_duration),
                        float(msg.final_duration), plan_id)


def shown(text: str, limit: int = 32) -> str:
    """``text`` cut to ``limit`` characters for an error message (a plan can
    carry a string of any length; the answer echoes a bounded part)."""
    return text if len(text) <= limit else text[:limit] + f"... ({len(text)} characters)"


def check_plan_bounds(msg: ContactPlan, limits: AdmissionLimits, robot: str, world_frame: str) -> None:
    """What a ContactPlan may hold before any of it is converted: counts,
    string lengths, the robot (a name of the running suite's robot, never a
    path), the frame and duplicate effectors in ``start``.

    Args:
        msg: The received plan.
        limits: Admission limits.
        robot: Name of the robot the suite runs.
        world_frame: The world frame's name ('' in a plan means it too).

    Raises:
        PlanError: ``too_many_phases``, ``too_many_contacts``,
            ``string_too_long``, ``unknown_robot``, ``wrong_robot``,
            ``bad_frame`` or ``duplicate_effector``.
    """
    if len(msg.phases) > limits.max_phases or len(msg.steps) > limits.max_phases:
        count, name = (len(msg.phases), "phases") if len(msg.phases) > limits.max_phases else (len(msg.steps), "steps")
        raise PlanError("too_many_phases", f"{count} {name}, at most {limits.max_phases} accepted", field=name)
    groups = [(f"phases[{i}].contacts", i, phase.contacts) for i, phase in enumerate(msg.phases)]
    groups.append(("start", None, msg.start))
    for where, phase, patches in groups:
        if len(patches) > limits.max_patches:
            raise PlanError("too_many_contacts", f"{len(patches)} contacts, at most {limits.max_patches}",
                            phase=phase, field=where.split(".")[-1])
    strings = [("robot", None, msg.robot), ("header.frame_id", None, msg.header.frame_id)]
    strings += [(f"contacts[{k}].effector", i, c.effector) for i, phase in enumerate(msg.phases)
                for k, c in enumerate(phase.contacts)]
    strings += [(f"start[{k}].effector", None, c.effector) for k, c in enumerate(msg.start)]
    strings += [(f"steps[{k}].effector", None, c.effector) for k, c in enumerate(msg.steps)]
    for where, phase, text in strings:
        if len(text) > limits.max_string_length:
            raise PlanError("string_too_long", f"'{shown(text)}' is longer than {limits.max_string_length} "
                            "characters", phase=phase, field=where)
    if msg.robot and msg.robot != robot:
        known = sorted(p.stem for p in (CONFIG_DIR / "robots").glob("*.yaml"))
        if msg.robot in known:
            raise PlanError("wrong_robot", f"this suite runs {robot}, not {msg.robot}", field="robot")
        raise PlanError("unknown_robot", f"'{shown(msg.robot)}' is not a robot name (known: {', '.join(known)})",
                        field="robot")
    if msg.header.frame_id not in ("", world_frame):
        raise PlanError("bad_frame", f"placements must be in '{world_frame}' (or leave frame_id empty), "
                        f"not '{shown(msg.header.frame_id)}'", field="header.frame_id")
    seen: set[str] = set()
    for k, patch in enumerate(msg.start):
        if patch.effector in seen:
            raise PlanError("duplicate_effector", f"effector '{patch.effector}' listed twice",
                            field=f"start[{k}].effector")
        seen.add(patch.effector)


def plan_msg_from_sequence(sequence: ContactSequence) -> ContactPlan:
    """ContactPlan in the explicit form that carries ``sequence``."""
    return ContactPlan(robot=sequence.robot, plan_id=int(sequence.plan_id),
                       phases=[ContactPhaseMsg(duration=float(p.duration),
                                               contacts=[patch_to_msg(c) for c in p.contacts])
                               for p in sequence.phases])


def sequence_to_msg(sequence: ContactSequence, start_time_s: float, frame_id: str) -> ContactSequenceMsg:
    """ContactSequence message; ``header.stamp`` = ``start_time_s`` [s], the start of phase 0."""
    msg = plan_msg_from_sequence(sequence)
    out = ContactSequenceMsg(plan_id=int(sequence.plan_id), robot=sequence.robot, phases=msg.phases)
    out.header.stamp = time_to_msg(start_time_s)
    out.header.frame_id = frame_id
    return out


def sequence_from_msg(msg: ContactSequenceMsg) -> tuple[ContactSequence, float]:
    """Sequence of a (validated) ContactSequence message and its start time [s]."""
    phases = tuple(
        ContactPhase(float(p.duration), tuple(
            ContactPatch(c.effector, xyz_of(c.placement.position),
                         rotation_from_quaternion(c.placement.orientation.x, c.placement.orientation.y,
                                                  c.placement.orientation.z, c.placement.orientation.w),
                         float(c.friction_coefficient)) for c in p.contacts))
        for p in msg.phases)
    return ContactSequence(msg.robot, phases, int(msg.plan_id)), time_from_msg(msg.header.stamp)


def phase_contact_points(phase: ContactPhase, robot: RobotConfig) -> dict[str, np.ndarray]:
    """World positions of the contact points of every effector of ``phase``, shape (P, 3) each."""
    return {patch.effector: patch.points_world(robot.effectors[patch.effector].points_in_contact_frame)
            for patch in phase.contacts}


def contact_points_world(sequence: ContactSequence, robot: RobotConfig, time_s: float) -> dict[str, np.ndarray]:
    """World positions of the contact points of every effector in contact at
    ``time_s`` [s] of the sequence (:meth:`~centroidal_lpg.contacts.ContactSequence.phase_at`),
    shape (P, 3) each."""
    return phase_contact_points(sequence.phase_at(time_s), robot)


def knot_contact_points(trajectory: CentroidalTrajectory, sequence: ContactSequence, robot: RobotConfig,
                        time_s: float) -> dict[str, np.ndarray]:
    """Contact points of the effectors in contact at ``time_s`` [s] of
    ``trajectory``: those of the phase its knots carry (the OCP's own
    assignment, never recomputed from a time), or for a trajectory without
    knot phases the sequence's phase at ``time_s``."""
    index = trajectory.phase_index_at(time_s)
    if index is None:
        return contact_points_world(sequence, robot, time_s)
    return phase_contact_points(sequence.phases[index], robot)


# --- centroidal states ----------------------------------------------------

def state_to_msg(state: CentroidalState, start_time_s: float, plan_id: int, frame_id: str,
                 points_world: Mapping[str, np.ndarray]) -> CentroidalStateMsg:
    """CentroidalState message stamped ``start_time_s + state.time`` [s],
    with ``plan_time = state.time``.

    Args:
        state: The state (its time is relative to the sequence start).
        start_time_s: Absolute time of the sequence start [s].
        plan_id: Plan the state belongs to.
        frame_id: World frame name.
        points_world: Contact point positions of the effectors in contact,
            shape (P, 3) each; effectors absent from it are not in contact
            and are left out of the message.
    """
    msg = CentroidalStateMsg(plan_id=int(plan_id), plan_time=float(state.time), com=point_msg(state.com),
                             com_velocity=vector_msg(state.com_velocity),
                             com_acceleration=vector_msg(state.com_acceleration),
                             angular_momentum=vector_msg(state.angular_momentum),
                             angular_momentum_rate=vector_msg(state.angular_momentum_rate))
    msg.header.stamp = time_to_msg(start_time_s + state.time)
    msg.header.frame_id = frame_id
    for effector, points in points_world.items():
        forces = np.asarray(state.contact_forces.get(effector, np.zeros_like(points)), dtype=float)
        origin = points.mean(axis=0)
        force = forces.sum(axis=0)
        torque = np.cross(points - origin, forces).sum(axis=0)
        contact = ContactForce(effector=effector,
                               points=[ContactPointForce(position=point_msg(p), force=vector_msg(f))
                                       for p, f in zip(points, forces)])
        contact.wrench.force = vector_msg(force)
        contact.wrench.torque = vector_msg(torque)
        msg.contacts.append(contact)
    return msg


def state_from_msg(msg: CentroidalStateMsg, start_time_s: float) -> CentroidalState:
    """CentroidalState of a message; its time is relative to ``start_time_s`` [s]."""
    forces = {c.effector: np.array([xyz_of(p.force) for p in c.points]).reshape(-1, 3) for c in msg.contacts}
    return CentroidalState(time_from_msg(msg.header.stamp) - start_time_s, xyz_of(msg.com),
                           xyz_of(msg.com_velocity), xyz_of(msg.com_acceleration),
                           xyz_of(msg.angular_momentum), xyz_of(msg.angular_momentum_rate), forces)


def state_is_finite(msg: CentroidalStateMsg) -> bool:
    """True when every number of a CentroidalState message is finite."""
    values = [msg.com.x, msg.com.y, msg.com.z]
    for vector in (msg.com_velocity, msg.com_acceleration, msg.angular_momentum, msg.angular_momentum_rate):
        values += [vector.x, vector.y, vector.z]
    for contact in msg.contacts:
        for point in contact.points:
            values += [point.force.x, point.force.y, point.force.z]
    return all(math.isfinite(v) for v in values)


def trajectory_to_msg(trajectory: CentroidalTrajectory, sequence: ContactSequence, robot: RobotConfig,
                      start_time_s: float, frame_id: str) -> CentroidalTrajectoryMsg:
    """CentroidalTrajectory message: one knot per grid time, stamped absolute
    (``start_time_s`` + knot time); the contacts of each knot are its phase's
    (:func:`knot_contact_points`: a knot at a touch-down has the landing
    contact, one at a lift-off no longer has the lifting one)."""
    msg = CentroidalTrajectoryMsg(plan_id=int(trajectory.plan_id))
    msg.header.stamp = time_to_msg(start_time_s + float(trajectory.times[0]))
    msg.header.frame_id = frame_id
    for k, time_s in enumerate(trajectory.times):
        state = CentroidalState(float(time_s), trajectory.com[k], trajectory.com_velocity[k],
                                trajectory.com_acceleration[k], trajectory.angular_momentum[k],
                                trajectory.angular_momentum_rate[k],
                                {name: f[k] for name, f in trajectory.contact_forces.items()})
        points = knot_contact_points(trajectory, sequence, robot, float(time_s))
        msg.knots.append(state_to_msg(state, start_time_s, trajectory.plan_id, frame_id, points))
    return msg


def trajectory_from_msg(msg: CentroidalTrajectoryMsg, start_time_s: float, mass: float) -> CentroidalTrajectory:
    """CentroidalTrajectory of a message (times relative to ``start_time_s`` [s]).

    An effector's forces are zero at the knots where it is not in contact.
    """
    states = [state_from_msg(k, start_time_s) for k in msg.knots]
    shapes: dict[str, int] = {}
    for state in states:
        for name, forces in state.contact_forces.items():
            shapes.setdefault(name, len(forces))
    forces = {name: np.array([s.contact_forces.get(name, np.zeros((count, 3))) for s in states])
              for name, count in shapes.items()}
    return CentroidalTrajectory(np.array([s.time for s in states]), np.array([s.com for s in states]),
                                np.array([s.com_velocity for s in states]),
                                np.array([s.com_acceleration for s in states]),
                                np.array([s.angular_momentum for s in states]),
                                np.array([s.angular_momentum_rate for s in states]),
                                forces, mass, int(msg.plan_id))


# --- filling messages from YAML dicts (what `ros2 topic pub` does) --------

def message_from_dict(message_type: type, data: Mapping[str, Any], where: str = ""):
    """Build a message from a YAML dict the way ``ros2 topic pub`` does.

    Omitted fields keep their defaults; unknown keys raise. Nested messages
    are dicts, arrays are lists.

    Raises:
        KeyError: Unknown field (the dotted path is in the message).
        TypeError: A value of the wrong kind.
    """
    msg = message_type()
    fields = msg.get_fields_and_field_types()
    for key, value in data.items():
        path = f"{where}.{key}" if where else key
        if key not in fields:
            raise KeyError(f"{message_type.__name__} has no field '{path}' (fields: {', '.join(fields)})")
        current = getattr(msg, key)
        type_name = fields[key]
        if type_name.startswith("sequence<") or type_name.endswith("]"):
            element = type_name[len("sequence<"):-1] if type_name.startswith("sequence<") \
                else type_name[:type_name.index("[")]
            element_type = _message_class(element) if "/" in element else None
            if not isinstance(value, list):
                raise TypeError(f"{path}: expected a list, got {type(value).__name__}")
            items = [message_from_dict(element_type, v, f"{path}[{i}]") if element_type else v
                     for i, v in enumerate(value)]
            setattr(msg, key, items)
        elif hasattr(current, "get_fields_and_field_types"):
            if not isinstance(value, Mapping):
                raise TypeError(f"{path}: expected a dict, got {type(value).__name__}")
            setattr(msg, key, message_from_dict(type(current), value, path))
        else:
            try:
                setattr(msg, key, value)
            except (AssertionError, TypeError, ValueError) as error:
                raise TypeError(f"{path}: {error}") from None
    return msg


def _message_class(type_name: str) -> type:
    import importlib

    package, name = type_name.split("/")
    return getattr(importlib.import_module(f"{package}.msg"), name)

