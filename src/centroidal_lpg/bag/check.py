"""The bag verifier: independent physical checks of a recorded run, ROS-free.

``python -m centroidal_lpg.bag check <bag>`` runs every check of
:data:`CHECKS` on a bag and exits 1 if any bound of ``config/check.yaml`` is
broken. Each check recomputes what it verifies from the message fields with
its own numpy code, or with Pinocchio directly on the robot's URDF
(example-robot-data); nothing of the code under test (OCP, IK, conversions)
is used, only the bag reader. A check whose topics are absent is ``n/a``.

Checks (name: what, unit of its value):

* ``finite``: non-finite numbers in any message of any topic [count];
* ``stamps``: how far a ``header.stamp`` goes back on its topic (per
  child frame on ``/tf``, per knot inside a horizon) [s];
* ``newton_euler_linear``: |m (c'' - g) - sum f| of ``centroidal_reference``
  and of every knot of ``centroidal_trajectory`` [N];
* ``newton_euler_angular``: |dL/dt - sum (p - c) x f| of the same states [N m];
* ``integration_com`` / ``_com_velocity`` / ``_angular_momentum``: knot k+1
  of a horizon against knot k integrated over the knots' dt with an affine
  wrench between them (the OCP's scheme: c'' and the torque about a fixed
  point are affine in time, so c is a cubic and dL/dt a quartic, integrated
  exactly by 3-node Gauss-Legendre) [m], [m/s], [kg m^2/s];
* ``friction``: max |f_t| / (mu f_n) at any contact point, normal and mu of
  the plan's patch [-];
* ``cop``: distance of each planar patch's centre of pressure (from its
  published wrench) outside its sole rectangle [m];
* ``contacts_plan``: distance of a published contact point from the patch of
  its effector in the plan (``contact_sequence``) at the state's stamp; an
  effector the plan has not in contact, or a planned contact left out, is
  infinitely far [m];
* ``swing_force``: |force| on an effector that is not in contact on every
  side of the stamp in the plan (swinging, or touching down / lifting off at
  that instant, where a continuous force is zero) [N];
* ``ik_com``: |CoM of joint_states + ik/base_pose - reference CoM| at equal
  stamps, ``pin.centerOfMass`` [m];
* ``ik_angular_momentum``: |L of the whole body - reference L|,
  ``pin.computeCentroidalMomentum`` [kg m^2/s];
* ``whole_body_force`` / ``whole_body_torque``: the free-flyer rows of
  ``pin.rnea(q, v, a) - sum J^T f`` with the reference's forces, moved to the
  CoM in world axes [N], [N m];
* ``joint_position`` / ``joint_velocity`` / ``joint_effort``: every
  JointState / JointTrajectory topic against the URDF's limits [rad or m
  beyond the limit], [-], [-] (effort only where efforts are published).

The whole-body checks take the free-flyer twist and acceleration from
``ik/base_twist`` / ``ik/base_accel`` (geometry_msgs TwistStamped /
AccelStamped, Pinocchio's free-flyer v[:6] and a[:6] in the base frame) at
the stamps where the IK published them, and the joint accelerations from
``joint_trajectory``. Without them (older bags) the twist is taken by central
differences of ``ik/base_pose`` (SE(3) log between neighbouring stamps,
second order in the period), and a stamp without both neighbours at the
same spacing is skipped. Either way the residuals are computed here, with
Pinocchio, from those states.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterator

import numpy as np
import yaml

CONFIG_DIR = Path(__file__).resolve().parents[3] / "config"
"""The repository's ``config/`` folder."""
DEFAULT_BOUNDS = CONFIG_DIR / "check.yaml"

TOPIC_REFERENCE = "/centroidal_reference"
TOPIC_TRAJECTORY = "/centroidal_trajectory"
TOPIC_SEQUENCE = "/contact_sequence"
TOPIC_JOINT_STATES = "/joint_states"
TOPIC_JOINT_TRAJECTORY = "/joint_trajectory"
TOPIC_BASE_POSE = "/ik/base_pose"
TOPIC_BASE_TWIST = "/ik/base_twist"
TOPIC_BASE_ACCEL = "/ik/base_accel"
TOPIC_STATUS = "/lpg/status"
TYPE_JOINT_STATE = "sensor_msgs/msg/JointState"
TYPE_JOINT_TRAJECTORY = "trajectory_msgs/msg/JointTrajectory"

TIME_TOLERANCE_S = 1e-6
"""A stamp this close to a phase boundary belongs to both phases [s] (stamps are ns)."""
ROUNDING = 1e-12
"""A value within this fraction of its bound (or absolute, for a zero bound)
passes: float64 rounding of what sits exactly on a bound, e.g. forces on the
friction cone's surface (4e-16 over) [-]."""
SPACING_TOLERANCE = 0.01
"""Central differences need both neighbours at spacings equal within this fraction [-]."""


GAUSS_3 = [(float(x + 1) / 2, float(w) / 2) for x, w in zip(*np.polynomial.legendre.leggauss(3))]
"""3-node Gauss-Legendre on [0, 1]: (node, weight), exact up to degree 5."""


class BagUnreadable(Exception):
    """The bag cannot be read (no metadata.yaml, corrupt file, unknown type)."""


# --- results --------------------------------------------------------------

@dataclass(frozen=True)
class Worst:
    """Where a check saw its largest value.

    Attributes:
        value: The value, in the check's unit.
        time_s: Stamp of the message (or knot) [s].
        topic: Topic it was read from.
        detail: What exactly (knot index, effector, joint).
    """

    value: float
    time_s: float
    topic: str
    detail: str = ""


@dataclass(frozen=True)
class CheckResult:
    """Outcome of one check over a bag.

    Attributes:
        name: Check name (``--require`` takes it).
        unit: Unit of ``bound`` and of the worst value.
        bound: Largest value that passes.
        samples: Values evaluated (0: n/a).
        violations: Values above ``bound``.
        worst: The largest value (None when n/a).
        note: Why it is n/a, or how the bound was derived.
    """

    name: str
    unit: str
    bound: float
    samples: int
    violations: int
    worst: Worst | None
    note: str = ""

    @property
    def status(self) -> str:
        """``pass``, ``FAIL`` or ``n/a`` (no sample: its topics are absent)."""
        if self.samples == 0:
            return "n/a"
        return "FAIL" if self.violations else "pass"

    @property
    def excess(self) -> float:
        """worst / bound, to rank the failures (inf for a zero bound) [-]."""
        if self.worst is None:
            return 0.0
        return self.worst.value / self.bound if self.bound > 0 else math.inf


@dataclass
class Collector:
    """Accumulates the values of one check."""

    name: str
    unit: str
    bound: float
    note: str = ""
    samples: int = 0
    violations: int = 0
    worst: Worst | None = None

    def add(self, value: float, time_s: float, topic: str, detail: str = "") -> None:
        """One value [unit]; NaN counts as a violation (worse than any number)."""
        value = math.inf if math.isnan(value) else float(value)
        self.samples += 1
        if value > self.bound + ROUNDING * max(self.bound, 1.0):
            self.violations += 1
        if self.worst is None or value > self.worst.value:
            self.worst = Worst(value, time_s, topic, detail)

    def result(self) -> CheckResult:
        """The typed result."""
        return CheckResult(self.name, self.unit, self.bound, self.samples, self.violations, self.worst,
                           self.note)


# --- bounds ---------------------------------------------------------------

@dataclass(frozen=True)
class Bounds:
    """The bounds of ``config/check.yaml``; defaults are the issue's values.

    Attributes:
        newton_euler_linear: |m (c'' - g) - sum f| [m g].
        newton_euler_angular: |dL/dt - sum (p - c) x f| [m g * 1 m].
        integration_com: Knot-to-knot CoM error [m].
        integration_com_velocity: Knot-to-knot CoM velocity error [m/s].
        integration_angular_momentum: Knot-to-knot L error per kg [m^2/s].
        friction_margin: |f_t| / (mu f_n) <= 1 - margin [-].
        cop_outside_patch: CoP outside its sole [m].
        contact_position: Published contact point off its plan patch [m].
        swing_force: Force on an effector out of contact [m g].
        ik_com: Whole-body CoM against the reference [m].
        ik_angular_momentum_relative: L error, fraction of max |L_ref| [-].
        ik_angular_momentum_absolute: L error floor [kg m^2/s].
        whole_body: Base-row residual [m g] (force), [m g * 1 m] (torque).
        joint_position: Beyond the URDF limits [rad or m].
        joint_velocity: |v| / URDF velocity limit [-].
        joint_effort: |tau| / URDF effort limit [-].
        stamp_backwards: A stamp earlier than its topic's previous one [s].
    """

    newton_euler_linear: float = 1e-6
    newton_euler_angular: float = 1e-6
    integration_com: float = 1e-4
    integration_com_velocity: float = 1e-4
    integration_angular_momentum: float = 1e-4
    friction_margin: float = 0.0
    cop_outside_patch: float = 1e-6
    contact_position: float = 1e-6
    swing_force: float = 1e-6
    ik_com: float = 1e-2
    ik_angular_momentum_relative: float = 0.1
    ik_angular_momentum_absolute: float = 1.0
    whole_body: float = 1e-2
    joint_position: float = 0.0
    joint_velocity: float = 1.0
    joint_effort: float = 1.0
    stamp_backwards: float = 0.0

    @classmethod
    def from_yaml(cls, path: Path | str = DEFAULT_BOUNDS) -> "Bounds":
        """Read the bounds; a missing key keeps its default.

        Raises:
            ValueError: Unknown key, or a value that is not a number >= 0.
        """
        data = yaml.safe_load(Path(path).read_text()) or {}
        known = {f.name for f in dataclasses.fields(cls)}
        values = {}
        for key, value in data.items():
            if key not in known:
                raise ValueError(f"{path}: unknown bound '{key}' (known: {', '.join(sorted(known))})")
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not value >= 0:
                raise ValueError(f"{path}: {key} = {value!r} is not a number >= 0")
            values[key] = float(value)
        return cls(**values)


# --- what the checks read -------------------------------------------------

def _xyz(v: Any) -> np.ndarray:
    return np.array([v.x, v.y, v.z], dtype=float)


def _stamp(header: Any) -> float:
    return header.stamp.sec + header.stamp.nanosec * 1e-9


def _stamp_ns(header: Any) -> int:
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


def _rotation(q: Any) -> np.ndarray:
    """Rotation matrix of a geometry_msgs/Quaternion (normalised)."""
    x, y, z, w = np.array([q.x, q.y, q.z, q.w]) / math.sqrt(q.x**2 + q.y**2 + q.z**2 + q.w**2)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


@dataclass(frozen=True)
class Patch:
    """A planned contact, world frame.

    Attributes:
        origin: Contact frame origin [m].
        rotation: Contact frame axes (z = normal), shape (3, 3).
        mu: Friction coefficient [-].
        planar: A sole rectangle (else a point).
        half_length: Half extent along the frame's x [m].
        half_width: Half extent along the frame's y [m].
    """

    origin: np.ndarray
    rotation: np.ndarray
    mu: float
    planar: bool
    half_length: float
    half_width: float

    def distance(self, point: np.ndarray) -> float:
        """Distance of ``point`` [m] from the patch (its rectangle, or its point)."""
        local = self.rotation.T @ (point - self.origin)
        if not self.planar:
            return float(np.linalg.norm(local))
        outside = np.maximum(np.abs(local[:2]) - [self.half_length, self.half_width], 0.0)
        return float(np.linalg.norm([outside[0], outside[1], local[2]]))


@dataclass(frozen=True)
class Phase:
    """A timed phase of a plan: [start, end] [s] and its patches by effector."""

    start: float
    end: float
    patches: dict[str, Patch]


@dataclass(frozen=True)
class StateSample:
    """A centroidal state read from a message (world frame, SI).

    Attributes:
        time_s: Stamp [s].
        topic: Topic.
        detail: ``knot k of the horizon stamped t`` for a knot, else empty.
        plan_id: Plan of the state.
        msg: The CentroidalState message.
    """

    time_s: float
    topic: str
    detail: str
    plan_id: int
    msg: Any


@dataclass
class BagData:
    """A bag's decoded messages and the robot they describe.

    Attributes:
        path: Bag folder.
        messages: ``{topic: [(receive time [ns], msg)]}``.
        types: Message type per topic.
        robot: Robot name (config/robots/<robot>.yaml).
    """

    path: Path
    messages: dict[str, list[tuple[int, Any]]]
    types: dict[str, str]
    robot: str

    @classmethod
    def read(cls, path: Path | str, robot: str | None = None) -> "BagData":
        """Decode every message of a closed bag.

        Raises:
            BagUnreadable: No metadata.yaml, or the reader failed.
        """
        from .reader import read_messages, topics

        path = Path(path)
        if not (path / "metadata.yaml").is_file():
            raise BagUnreadable(f"{path}: no metadata.yaml (a killed recorder? `bag repair` closes it)")
        try:
            types = {info.topic: info.type_name for info in topics(path)}
            messages = read_messages(path)
        except Exception as error:  # noqa: BLE001  (any reader failure means unreadable)
            raise BagUnreadable(f"{path}: {error}") from error
        if robot is None:
            sequences = messages.get(TOPIC_SEQUENCE, [])
            robot = sequences[0][1].robot if sequences and sequences[0][1].robot else "talos"
        return cls(path, messages, types, robot)

    def of(self, topic: str) -> list[Any]:
        """Messages of ``topic`` in receive order."""
        return [m for _, m in self.messages.get(topic, [])]

    @functools.cached_property
    def robot_config(self) -> dict:
        """config/robots/<robot>.yaml as data.

        Raises:
            BagUnreadable: No such robot.
        """
        path = CONFIG_DIR / "robots" / f"{self.robot}.yaml"
        if not path.is_file():
            raise BagUnreadable(f"unknown robot '{self.robot}' (no {path})")
        return yaml.safe_load(path.read_text())

    @functools.cached_property
    def model(self) -> Any:
        """Pinocchio model of the robot's URDF with a free-flyer root."""
        import pinocchio as pin

        from ..robot import example_robot_data_dir  # where the URDF package is installed

        urdf = example_robot_data_dir() / self.robot_config["urdf"]
        return pin.buildModelFromUrdf(str(urdf), pin.JointModelFreeFlyer())

    @functools.cached_property
    def mass(self) -> float:
        """Total mass of the URDF [kg]."""
        import pinocchio as pin

        return float(pin.computeTotalMass(self.model))

    @functools.cached_property
    def gravity(self) -> np.ndarray:
        """Pinocchio's gravity vector [m/s^2]."""
        return np.array(self.model.gravity.linear, dtype=float)

    @property
    def weight(self) -> float:
        """m g [N]."""
        return self.mass * float(np.linalg.norm(self.gravity))

    @functools.cached_property
    def integration_errors(self) -> list[tuple[float, str, np.ndarray]]:
        """:func:`integration_errors` of this bag (three checks read them)."""
        return integration_errors(self)

    def states(self) -> Iterator[StateSample]:
        """Every centroidal state with forces: references, then horizon knots."""
        for msg in self.of(TOPIC_REFERENCE):
            yield StateSample(_stamp(msg.header), TOPIC_REFERENCE, "", msg.plan_id, msg)
        for horizon in self.of(TOPIC_TRAJECTORY):
            start = _stamp(horizon.header)
            for k, knot in enumerate(horizon.knots):
                yield StateSample(_stamp(knot.header), TOPIC_TRAJECTORY,
                                  f"knot {k} of the horizon stamped {start:.3f} s", horizon.plan_id, knot)

    def plans(self) -> dict[int, list[Phase]]:
        """Timed phases of every ``contact_sequence`` by plan id."""
        config = self.robot_config
        effectors = config.get("effectors", {})
        default_mu = float(config.get("default_friction", 0.5))
        plans = {}
        for sequence in self.of(TOPIC_SEQUENCE):
            start, phases = _stamp(sequence.header), []
            for phase in sequence.phases:
                patches = {}
                for contact in phase.contacts:
                    effector = effectors.get(contact.effector, {})
                    planar = {1: True, 2: False}.get(contact.contact_type, effector.get("kind") == "planar")
                    patches[contact.effector] = Patch(
                        _xyz(contact.placement.position), _rotation(contact.placement.orientation),
                        contact.friction_coefficient or default_mu, planar,
                        float(effector.get("half_length", 0.0)), float(effector.get("half_width", 0.0)))
                phases.append(Phase(start, start + phase.duration, patches))
                start += phase.duration
            plans[sequence.plan_id] = phases
        return plans


def phases_at(phases: list[Phase], time_s: float) -> list[Phase]:
    """The phases whose closed interval holds ``time_s`` (two at a boundary);
    the last phase lasts for ever (the plan ends at rest in its contacts)."""
    return [p for i, p in enumerate(phases) if p.start - TIME_TOLERANCE_S <= time_s
            and (time_s <= p.end + TIME_TOLERANCE_S or i == len(phases) - 1)]


def point_forces(msg: Any) -> Iterator[tuple[str, np.ndarray, np.ndarray]]:
    """(effector, point [m], force [N]) of every contact point of a state."""
    for contact in msg.contacts:
        for point in contact.points:
            yield contact.effector, _xyz(point.position), _xyz(point.force)


# --- the checks -----------------------------------------------------------

CheckFunction = Callable[[BagData, Bounds], CheckResult]
CHECKS: dict[str, CheckFunction] = {}
"""Every check by name, in report order."""


def check(name: str) -> Callable[[CheckFunction], CheckFunction]:
    """Register a check under ``name``."""
    def register(function: CheckFunction) -> CheckFunction:
        CHECKS[name] = function
        return function
    return register


def _numbers(value: Any) -> Iterator[float]:
    """Every float of a decoded message, recursively."""
    if isinstance(value, float):
        yield value
    elif isinstance(value, np.ndarray):
        if value.dtype.kind == "f":
            yield from value.ravel().tolist()
    elif isinstance(value, (list, tuple)):
        for item in value:
            yield from _numbers(item)
    elif dataclasses.is_dataclass(value):
        for name in _field_names(type(value)):
            yield from _numbers(getattr(value, name))


@functools.lru_cache(maxsize=None)
def _field_names(kind: type) -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(kind))


def _message_stamp(msg: Any, receive_ns: int) -> float:
    header = getattr(msg, "header", None)
    return _stamp(header) if header is not None else receive_ns * 1e-9


@check("finite")
def check_finite(bag: BagData, bounds: Bounds) -> CheckResult:
    """Non-finite numbers per message, on every topic [count] (bound 0)."""
    out = Collector("finite", "count", 0.0)
    for topic, entries in bag.messages.items():
        for receive_ns, msg in entries:
            bad = sum(1 for x in _numbers(msg) if not math.isfinite(x))
            out.add(bad, _message_stamp(msg, receive_ns), topic)
    return out.result()


@check("stamps")
def check_stamps(bag: BagData, bounds: Bounds) -> CheckResult:
    """How far header.stamp goes back within a topic [s]; on lpg/status
    within each kind of report (source and reason): several reporters
    share it, and a report is stamped with the time it is about (an IK
    failure with its reference's), not with when it was sent."""
    out = Collector("stamps", "s", bounds.stamp_backwards)
    for topic, entries in bag.messages.items():
        series: dict[str, list[int]] = {}
        for _, msg in entries:
            if topic == TOPIC_STATUS:
                series.setdefault(f"{msg.source} {msg.error_reason}", []).append(_stamp_ns(msg.header))
            elif hasattr(msg, "header"):
                series.setdefault("", []).append(_stamp_ns(msg.header))
            elif topic == "/tf":  # one stream per child frame
                for transform in msg.transforms:
                    series.setdefault(transform.child_frame_id, []).append(_stamp_ns(transform.header))
        if topic == TOPIC_TRAJECTORY:
            for horizon in (m for _, m in entries):
                series[f"knots of {_stamp(horizon.header):.3f}"] = [_stamp_ns(k.header) for k in horizon.knots]
        for key, stamps in series.items():
            previous = stamps[0] if stamps else 0
            for stamp in stamps[1:]:
                out.add(max(previous - stamp, 0) * 1e-9, stamp * 1e-9, topic, key)
                previous = max(previous, stamp)
    return out.result()


@check("newton_euler_linear")
def check_newton_euler_linear(bag: BagData, bounds: Bounds) -> CheckResult:
    """|m (c'' - g) - sum f| of every centroidal state [N]."""
    out = Collector("newton_euler_linear", "N", bounds.newton_euler_linear * bag.weight)
    mass, gravity = bag.mass, bag.gravity
    for state in bag.states():
        total = sum((f for _, _, f in point_forces(state.msg)), np.zeros(3))
        residual = mass * (_xyz(state.msg.com_acceleration) - gravity) - total
        out.add(float(np.linalg.norm(residual)), state.time_s, state.topic, state.detail)
    return out.result()


@check("newton_euler_angular")
def check_newton_euler_angular(bag: BagData, bounds: Bounds) -> CheckResult:
    """|dL/dt - sum (p - c) x f| of every centroidal state [N m]."""
    out = Collector("newton_euler_angular", "N m", bounds.newton_euler_angular * bag.weight * 1.0)  # 1 m lever
    for state in bag.states():
        com = _xyz(state.msg.com)
        torque = sum((np.cross(p - com, f) for _, p, f in point_forces(state.msg)), np.zeros(3))
        residual = _xyz(state.msg.angular_momentum_rate) - torque
        out.add(float(np.linalg.norm(residual)), state.time_s, state.topic, state.detail)
    return out.result()


def integrate_interval(knot0: Any, knot1: Any, mass: float, gravity: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(c, c', L) at knot1's stamp from knot0's state, with c'' affine between
    the knots' accelerations and the torque about the world origin affine
    between the knots' (dL/dt + c x m (c'' - g)) [m], [m/s], [kg m^2/s]."""
    h = _stamp(knot1.header) - _stamp(knot0.header)
    c0, v0, L0 = _xyz(knot0.com), _xyz(knot0.com_velocity), _xyz(knot0.angular_momentum)
    a0, a1 = _xyz(knot0.com_acceleration), _xyz(knot1.com_acceleration)
    c1 = c0 + v0 * h + h * h * (a0 / 3 + a1 / 6)
    v1 = v0 + h * (a0 + a1) / 2
    torque0 = _xyz(knot0.angular_momentum_rate) + np.cross(c0, mass * (a0 - gravity))
    torque1 = _xyz(knot1.angular_momentum_rate) + np.cross(_xyz(knot1.com), mass * (a1 - gravity))
    L1 = L0.copy()
    # dL/dt = T_O(t) - c(t) x m (c''(t) - g) is a quartic: 3 Gauss-Legendre nodes are exact
    for sigma, weight in GAUSS_3:
        t = sigma * h
        acceleration = (1 - sigma) * a0 + sigma * a1
        com = c0 + v0 * t + a0 * t * t / 2 + (a1 - a0) * t * t * sigma / 6
        torque = (1 - sigma) * torque0 + sigma * torque1
        L1 += weight * h * (torque - np.cross(com, mass * (acceleration - gravity)))
    return c1, v1, L1


def integration_errors(bag: BagData) -> list[tuple[float, str, np.ndarray]]:
    """(stamp of knot k+1 [s], which knots, |error| of c [m], c' [m/s], L
    [kg m^2/s]) of every interval of every horizon."""
    errors = []
    mass, gravity = bag.mass, bag.gravity
    for horizon in bag.of(TOPIC_TRAJECTORY):
        start = _stamp(horizon.header)
        for k in range(len(horizon.knots) - 1):
            knot0, knot1 = horizon.knots[k], horizon.knots[k + 1]
            predicted = integrate_interval(knot0, knot1, mass, gravity)
            published = (_xyz(knot1.com), _xyz(knot1.com_velocity), _xyz(knot1.angular_momentum))
            errors.append((_stamp(knot1.header), f"knot {k} -> {k + 1} of the horizon stamped {start:.3f} s",
                           np.array([np.linalg.norm(p - q) for p, q in zip(predicted, published)])))
    return errors


def _integration(bag: BagData, name: str, unit: str, index: int, bound: float) -> CheckResult:
    out = Collector(name, unit, bound)
    for time_s, detail, errors in bag.integration_errors:
        out.add(float(errors[index]), time_s, TOPIC_TRAJECTORY, detail)
    return out.result()


@check("integration_com")
def check_integration_com(bag: BagData, bounds: Bounds) -> CheckResult:
    """|c at knot k+1 - c integrated from knot k| [m]."""
    return _integration(bag, "integration_com", "m", 0, bounds.integration_com)


@check("integration_com_velocity")
def check_integration_com_velocity(bag: BagData, bounds: Bounds) -> CheckResult:
    """|c' at knot k+1 - c' integrated from knot k| [m/s]."""
    return _integration(bag, "integration_com_velocity", "m/s", 1, bounds.integration_com_velocity)


@check("integration_angular_momentum")
def check_integration_angular_momentum(bag: BagData, bounds: Bounds) -> CheckResult:
    """|L at knot k+1 - L integrated from knot k| [kg m^2/s]."""
    bound = bounds.integration_angular_momentum * bag.mass
    return _integration(bag, "integration_angular_momentum", "kg m^2/s", 2, bound)


def _planned_states(bag: BagData) -> Iterator[tuple[StateSample, list[Phase]]]:
    """Every state with forces and the plan phases at its stamp (plan known)."""
    plans = bag.plans()
    for state in bag.states():
        if state.plan_id in plans:
            yield state, phases_at(plans[state.plan_id], state.time_s)


def _patch(phases: list[Phase], effector: str, point: np.ndarray) -> Patch | None:
    """The effector's patch nearest ``point`` in ``phases`` (None: not in contact)."""
    patches = [p.patches[effector] for p in phases if effector in p.patches]
    return min(patches, key=lambda patch: patch.distance(point)) if patches else None


def friction_ratio(force: np.ndarray, patch: Patch, tiny: float) -> float:
    """|f_t| / (mu f_n) of a point force [N] on ``patch`` [-]: 0 for no force
    (|f| <= ``tiny`` [N]), inf for a pulling one."""
    normal = patch.rotation[:, 2]
    pressing = float(force @ normal)
    tangential = float(np.linalg.norm(force - pressing * normal))
    if pressing > 0:
        return tangential / (patch.mu * pressing)
    return 0.0 if np.linalg.norm(force) <= tiny else math.inf


@check("friction")
def check_friction(bag: BagData, bounds: Bounds) -> CheckResult:
    """max |f_t| / (mu f_n) at each state's contact points [-]."""
    out = Collector("friction", "-", 1.0 - bounds.friction_margin)
    tiny = 1e-9 * bag.weight  # below this a point carries no force [N]
    for state, phases in _planned_states(bag):
        for effector, point, force in point_forces(state.msg):
            patch = _patch(phases, effector, point)
            if patch is None:
                continue  # contacts_plan reports it
            out.add(friction_ratio(force, patch, tiny), state.time_s, state.topic, f"{effector} {state.detail}".strip())
    return out.result()


@check("cop")
def check_cop(bag: BagData, bounds: Bounds) -> CheckResult:
    """Distance of each planar patch's CoP outside its rectangle [m], from
    the published wrench (torque about the points' centroid, world axes)."""
    out = Collector("cop", "m", bounds.cop_outside_patch)
    for state, phases in _planned_states(bag):
        for contact in state.msg.contacts:
            if not contact.points:
                continue
            centroid = np.mean([_xyz(p.position) for p in contact.points], axis=0)
            patch = _patch(phases, contact.effector, centroid)
            if patch is None or not patch.planar:
                continue
            force = patch.rotation.T @ _xyz(contact.wrench.force)
            torque = patch.rotation.T @ _xyz(contact.wrench.torque)
            if force[2] <= 1e-9 * bag.weight:
                continue  # unloaded: no CoP (friction reports a pulling patch)
            # CoP on the sole plane z = 0 of the patch frame, from the torque about the centroid
            offset = patch.rotation.T @ (centroid - patch.origin)
            cop = offset[:2] + np.array([-torque[1], torque[0]]) / force[2]
            outside = np.maximum(np.abs(cop) - [patch.half_length, patch.half_width], 0.0)
            out.add(float(np.linalg.norm(outside)), state.time_s, state.topic,
                    f"{contact.effector} {state.detail}".strip())
    return out.result()


@check("contacts_plan")
def check_contacts_plan(bag: BagData, bounds: Bounds) -> CheckResult:
    """Distance of the published contact points from the plan's patches [m];
    inf for a contact the plan does not have, or a planned one left out."""
    out = Collector("contacts_plan", "m", bounds.contact_position)
    for state, phases in _planned_states(bag):
        published = {c.effector for c in state.msg.contacts}
        # at a boundary the state may follow either phase
        if phases and not any(set(p.patches) == published for p in phases):
            planned = " or ".join(sorted("{" + ", ".join(sorted(p.patches)) + "}" for p in phases))
            out.add(math.inf, state.time_s, state.topic,
                    f"contacts {{{', '.join(sorted(published))}}}, plan {planned} {state.detail}".strip())
            continue
        for effector, point, _ in point_forces(state.msg):
            patch = _patch(phases, effector, point)
            out.add(math.inf if patch is None else patch.distance(point), state.time_s, state.topic,
                    f"{effector} {state.detail}".strip())
    return out.result()


@check("swing_force")
def check_swing_force(bag: BagData, bounds: Bounds) -> CheckResult:
    """|force| of an effector not in contact in every phase at the stamp [N]."""
    out = Collector("swing_force", "N", bounds.swing_force * bag.weight)
    for state, phases in _planned_states(bag):
        totals: dict[str, np.ndarray] = {}
        for effector, _, force in point_forces(state.msg):
            totals[effector] = totals.get(effector, np.zeros(3)) + force
        for effector, total in totals.items():
            if not all(effector in p.patches for p in phases) or not phases:
                out.add(float(np.linalg.norm(total)), state.time_s, state.topic,
                        f"{effector} {state.detail}".strip())
    return out.result()


# --- whole body -----------------------------------------------------------

@dataclass(frozen=True)
class BodySample:
    """The IK's whole-body state at one stamp.

    Attributes:
        time_s: Stamp [s].
        q: Configuration (free-flyer first), shape (nq,).
        v: Velocity (base twist as published, else by central differences), shape (nv,).
        a: Acceleration (None without joint_trajectory), shape (nv,).
    """

    time_s: float
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray | None


def _joint_indices(model: Any, names: list[str]) -> tuple[list[int], list[int]]:
    """idx_q, idx_v of the named (1-dof) joints.

    Raises:
        BagUnreadable: A joint the URDF does not have (another robot's bag?).
    """
    idx_q, idx_v = [], []
    for name in names:
        if not model.existJointName(name):
            raise BagUnreadable(f"joint '{name}' is not in the URDF (robot '{model.name}')")
        joint = model.joints[model.getJointId(name)]
        idx_q.append(joint.idx_q)
        idx_v.append(joint.idx_v)
    return idx_q, idx_v


def body_samples(bag: BagData) -> tuple[list[BodySample], str]:
    """Whole-body states at the stamps of joint_states that have a base pose
    and a published base twist (and acceleration), or else both neighbours at
    one spacing; and why there are none."""
    import pinocchio as pin

    joints = {_stamp_ns(m.header): m for m in bag.of(TOPIC_JOINT_STATES)}
    poses = {_stamp_ns(m.header): m.pose for m in bag.of(TOPIC_BASE_POSE)}
    accelerations = {_stamp_ns(m.header): m for m in bag.of(TOPIC_JOINT_TRAJECTORY) if m.points}
    twists = {_stamp_ns(m.header): m.twist for m in bag.of(TOPIC_BASE_TWIST)}
    base_accelerations = {_stamp_ns(m.header): m.accel for m in bag.of(TOPIC_BASE_ACCEL)}
    stamps = sorted(set(joints) & set(poses))
    if not stamps:
        return [], f"needs {TOPIC_JOINT_STATES} and {TOPIC_BASE_POSE} at equal stamps"
    model = bag.model
    actuated = {model.names[j] for j in range(2, model.njoints)}
    missing = actuated - set(joints[stamps[0]].name)
    if missing:
        return [], f"{TOPIC_JOINT_STATES} lacks {len(missing)} URDF joints ({', '.join(sorted(missing)[:3])}, ...)"

    def placement(stamp: int) -> Any:
        pose = poses[stamp]
        return pin.XYZQUATToSE3(np.array([pose.position.x, pose.position.y, pose.position.z, pose.orientation.x,
                                          pose.orientation.y, pose.orientation.z, pose.orientation.w]))

    def published(stamp: int) -> tuple[np.ndarray, np.ndarray | None] | None:
        """The base twist and acceleration as the IK published them, or None."""
        if stamp not in twists:
            return None
        twist, accel = twists[stamp], base_accelerations.get(stamp)
        base_v = np.concatenate([_xyz(twist.linear), _xyz(twist.angular)])
        base_a = None if accel is None else np.concatenate([_xyz(accel.linear), _xyz(accel.angular)])
        return base_v, base_a

    def differenced(before: int, stamp: int, after: int) -> tuple[np.ndarray, np.ndarray] | None:
        """The base twist and acceleration by central differences of the poses, or None."""
        h_back, h_front = (stamp - before) * 1e-9, (after - stamp) * 1e-9
        if abs(h_back - h_front) > SPACING_TOLERANCE * h_front:
            return None
        M_before, M, M_after = placement(before), placement(stamp), placement(after)
        # local twists over each neighbouring period (the free flyer's q (+) v h = M exp(v h))
        back = pin.log6(M_before.inverse() * M).vector / h_back
        front = pin.log6(M.inverse() * M_after).vector / h_front
        return (back + front) / 2, (front - back) / ((h_back + h_front) / 2)

    samples = []
    for k, stamp in enumerate(stamps):
        base = published(stamp)
        if base is None and 0 < k < len(stamps) - 1:
            base = differenced(stamps[k - 1], stamp, stamps[k + 1])
        if base is None:
            continue
        msg = joints[stamp]
        idx_q, idx_v = _joint_indices(model, list(msg.name))
        q = np.zeros(model.nq)
        q[:7] = pin.SE3ToXYZQUAT(placement(stamp))
        q[idx_q] = msg.position
        v = np.zeros(model.nv)
        v[:6] = base[0]
        v[idx_v] = msg.velocity
        a = None
        if stamp in accelerations and base[1] is not None:
            trajectory = accelerations[stamp]
            a = np.zeros(model.nv)
            a[:6] = base[1]
            a[_joint_indices(model, list(trajectory.joint_names))[1]] = trajectory.points[0].accelerations
        samples.append(BodySample(stamp * 1e-9, q, v, a))
    return samples, "" if samples else (f"no joint_states stamp with {TOPIC_BASE_TWIST} or both neighbours at "
                                        f"one spacing")


def _references_by_stamp(bag: BagData) -> dict[int, Any]:
    return {_stamp_ns(m.header): m for m in bag.of(TOPIC_REFERENCE)}


def ik_com_errors(bag: BagData) -> tuple[list[tuple[float, float]], str]:
    """(stamp [s], |pin.centerOfMass(q) - reference CoM| [m]) at the stamps
    that have joint_states, ik/base_pose and a reference; and why there are none."""
    import pinocchio as pin

    references = _references_by_stamp(bag)
    if not references:
        return [], f"needs {TOPIC_REFERENCE}"
    joints = {_stamp_ns(m.header): m for m in bag.of(TOPIC_JOINT_STATES)}
    poses = {_stamp_ns(m.header): m.pose for m in bag.of(TOPIC_BASE_POSE)}
    stamps = sorted(set(joints) & set(poses) & set(references))
    if not stamps:
        return [], f"needs {TOPIC_JOINT_STATES}, {TOPIC_BASE_POSE} and {TOPIC_REFERENCE} at equal stamps"
    model = bag.model
    data = model.createData()
    errors = []
    for stamp in stamps:
        pose, msg = poses[stamp], joints[stamp]
        q = pin.neutral(model)
        q[:7] = [pose.position.x, pose.position.y, pose.position.z, pose.orientation.x, pose.orientation.y,
                 pose.orientation.z, pose.orientation.w]
        q[_joint_indices(model, list(msg.name))[0]] = msg.position
        com = pin.centerOfMass(model, data, q)
        errors.append((stamp * 1e-9, float(np.linalg.norm(com - _xyz(references[stamp].com)))))
    return errors, ""


def ik_angular_momentum_bound(bag: BagData, bounds: Bounds) -> tuple[float, float]:
    """(bound [kg m^2/s], max |L_ref| [kg m^2/s]): max(relative x max |L_ref|, absolute)."""
    peak = max((np.linalg.norm(_xyz(m.angular_momentum)) for m in bag.of(TOPIC_REFERENCE)), default=0.0)
    return max(bounds.ik_angular_momentum_relative * peak, bounds.ik_angular_momentum_absolute), float(peak)


def ik_angular_momentum_errors(bag: BagData) -> tuple[list[tuple[float, float]], str]:
    """(stamp [s], |L of pin.computeCentroidalMomentum(q, v) - reference L|
    [kg m^2/s]) at the :func:`body_samples` stamps that have a reference; and
    why there are none."""
    import pinocchio as pin

    references = _references_by_stamp(bag)
    samples, why = body_samples(bag) if references else ([], f"needs {TOPIC_REFERENCE}")
    errors = []
    if samples:
        data = bag.model.createData()
    for sample in samples:
        reference = references.get(round(sample.time_s * 1e9))
        if reference is None:
            continue
        momentum = pin.computeCentroidalMomentum(bag.model, data, sample.q, sample.v)
        errors.append((sample.time_s, float(np.linalg.norm(np.asarray(momentum.angular)
                                                           - _xyz(reference.angular_momentum)))))
    return errors, why


@check("ik_com")
def check_ik_com(bag: BagData, bounds: Bounds) -> CheckResult:
    """|pin.centerOfMass(q) - reference CoM| at equal stamps [m]."""
    out = Collector("ik_com", "m", bounds.ik_com)
    errors, out.note = ik_com_errors(bag)
    for time_s, error in errors:
        out.add(error, time_s, TOPIC_JOINT_STATES)
    return out.result()


@check("ik_angular_momentum")
def check_ik_angular_momentum(bag: BagData, bounds: Bounds) -> CheckResult:
    """|L of pin.computeCentroidalMomentum(q, v) - reference L| [kg m^2/s];
    bound max(relative x max |L_ref|, absolute)."""
    bound, peak = ik_angular_momentum_bound(bag, bounds)
    out = Collector("ik_angular_momentum", "kg m^2/s", bound, note=f"max |L_ref| = {peak:.3g} kg m^2/s")
    errors, why = ik_angular_momentum_errors(bag)
    out.note = why or out.note
    for time_s, error in errors:
        out.add(error, time_s, TOPIC_JOINT_STATES)
    return out.result()


def _whole_body(bag: BagData, bounds: Bounds, torque_rows: bool) -> CheckResult:
    import pinocchio as pin

    name = "whole_body_torque" if torque_rows else "whole_body_force"
    out = Collector(name, "N m" if torque_rows else "N", bounds.whole_body * bag.weight)  # 1 m lever for N m
    references = _references_by_stamp(bag)
    samples, why = body_samples(bag) if references else ([], f"needs {TOPIC_REFERENCE}")
    samples = [s for s in samples if s.a is not None and round(s.time_s * 1e9) in references]
    out.note = why or ("" if samples else f"needs {TOPIC_JOINT_TRAJECTORY} accelerations at the references' stamps")
    if not samples:
        return out.result()
    model = bag.model
    data = model.createData()
    for sample in samples:
        tau = pin.rnea(model, data, sample.q, sample.v, sample.a)
        base = pin.XYZQUATToSE3(sample.q[:7])
        rotation, origin = base.rotation, base.translation
        com = pin.centerOfMass(model, data, sample.q)
        # base rows of J^T f for a world point force: the force and its moment about the base origin
        force = rotation @ tau[:3]
        torque = rotation @ tau[3:6]
        for _, point, f in point_forces(references[round(sample.time_s * 1e9)]):
            force -= f
            torque -= np.cross(point - origin, f)
        torque_about_com = torque + np.cross(origin - com, force)
        value = np.linalg.norm(torque_about_com if torque_rows else force)
        out.add(float(value), sample.time_s, TOPIC_JOINT_STATES, f"with the forces of {TOPIC_REFERENCE}")
    return out.result()


@check("whole_body_force")
def check_whole_body_force(bag: BagData, bounds: Bounds) -> CheckResult:
    """|force rows of rnea(q, v, a) - sum J^T f| [N]."""
    return _whole_body(bag, bounds, torque_rows=False)


@check("whole_body_torque")
def check_whole_body_torque(bag: BagData, bounds: Bounds) -> CheckResult:
    """|torque rows of rnea(q, v, a) - sum J^T f| about the CoM [N m]."""
    return _whole_body(bag, bounds, torque_rows=True)


# --- joint limits ---------------------------------------------------------

def _joint_series(bag: BagData, kind: str) -> Iterator[tuple[str, float, list[str], np.ndarray]]:
    """(topic, stamp [s], names, values) of ``kind`` (position, velocity,
    effort) on every JointState and JointTrajectory topic, where published."""
    plural = {"position": "positions", "velocity": "velocities", "effort": "effort"}[kind]
    for topic, type_name in bag.types.items():
        if type_name == TYPE_JOINT_STATE:
            for msg in bag.of(topic):
                values = np.asarray(getattr(msg, kind), dtype=float)
                if len(values):
                    yield topic, _stamp(msg.header), list(msg.name), values
        elif type_name == TYPE_JOINT_TRAJECTORY:
            for msg in bag.of(topic):
                for point in msg.points:
                    values = np.asarray(getattr(point, plural), dtype=float)
                    if len(values):
                        yield topic, _stamp(msg.header), list(msg.joint_names), values


def _joint_limit(bag: BagData, bounds: Bounds, kind: str) -> CheckResult:
    unit = "rad or m" if kind == "position" else "-"
    out = Collector(f"joint_{kind}", unit, getattr(bounds, f"joint_{kind}"))
    for topic, time_s, names, values in _joint_series(bag, kind):
        model = bag.model
        idx_q, idx_v = _joint_indices(model, names)
        if kind == "position":
            lower, upper = model.lowerPositionLimit[idx_q], model.upperPositionLimit[idx_q]
            excess = np.maximum(lower - values, values - upper)
        else:
            limit = (model.velocityLimit if kind == "velocity" else model.effortLimit)[idx_v]
            excess = np.abs(values) / limit
        worst = int(np.argmax(excess))
        out.add(float(excess[worst]), time_s, topic, names[worst])
    return out.result()


@check("joint_position")
def check_joint_position(bag: BagData, bounds: Bounds) -> CheckResult:
    """How far a joint goes beyond its URDF position limits [rad or m]."""
    return _joint_limit(bag, bounds, "position")


@check("joint_velocity")
def check_joint_velocity(bag: BagData, bounds: Bounds) -> CheckResult:
    """max |v| / URDF velocity limit [-]."""
    return _joint_limit(bag, bounds, "velocity")


@check("joint_effort")
def check_joint_effort(bag: BagData, bounds: Bounds) -> CheckResult:
    """max |tau| / URDF effort limit [-], where efforts are published."""
    return _joint_limit(bag, bounds, "effort")


# --- report ---------------------------------------------------------------

def run_checks(bag: BagData, bounds: Bounds | None = None) -> list[CheckResult]:
    """Every check of :data:`CHECKS` on ``bag``."""
    bounds = bounds or Bounds.from_yaml()
    return [function(bag, bounds) for function in CHECKS.values()]


def format_report(results: list[CheckResult]) -> str:
    """One row per check, then the worst violation with its time and topic."""
    lines = [f"{'check':30s} {'status':6s} {'worst':>11s} {'bound':>11s} {'unit':9s} {'violations':>15s}  at"]
    for r in results:
        worst = f"{r.worst.value:11.3e}" if r.worst else f"{'-':>11s}"
        where = f"t = {r.worst.time_s:.3f} s {r.worst.topic} {r.worst.detail}".rstrip() if r.worst else r.note
        lines.append(f"{r.name:30s} {r.status:6s} {worst} {r.bound:11.3e} {r.unit:9s} "
                     f"{f'{r.violations}/{r.samples}':>15s}  {where}")
    failed = [r for r in results if r.status == "FAIL"]
    if failed:
        r = max(failed, key=lambda result: result.excess)
        lines.append(f"worst violation: {r.name} = {r.worst.value:.3e} {r.unit} > {r.bound:.3e} at "
                     f"t = {r.worst.time_s:.3f} s on {r.worst.topic} {r.worst.detail}".rstrip())
    else:
        lines.append("no bound broken")
    return "\n".join(lines)


def exit_code(results: list[CheckResult], required: list[str]) -> int:
    """1 if a bound is broken or a required check is n/a, else 0."""
    by_name = {r.name: r for r in results}
    if any(r.status == "FAIL" for r in results) or any(by_name[n].status == "n/a" for n in required):
        return 1
    return 0
