"""Typed settings of the whole-body IK, read from ``config/ik.yaml``."""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import yaml

from centroidal_lpg.exceptions import ConfigError
from centroidal_lpg.robot import CONFIG_DIR

DEFAULT_PATH = CONFIG_DIR / "ik.yaml"
"""The repository's ``config/ik.yaml``."""
IK_REVISION = 5
"""Bumped by any change of the IK's code that changes its motions (a change
of its settings shows in ``IkSettings.fingerprint`` by itself): benchmark
records made with another revision are not reused. 2: contacts projected
back onto their anchors after each step; 3: the base takes its share of
that projection; 4: the swing task yields to a lagging CoM (``SwingYield``); 5: joint torques
within their effort limits in the QP (``LimitSettings.effort_fraction``)."""


@dataclass(frozen=True)
class TaskGains:
    """Weight and PD gains of a tracking task.

    Attributes:
        weight: Cost weight of the task residual [-].
        kp: Proportional gain on the position error [1/s^2].
        kd: Derivative gain on the velocity error [1/s].
    """

    weight: float = 1.0
    kp: float = 0.0
    kd: float = 0.0


@dataclass(frozen=True)
class ContactGains:
    """Baumgarte stabilisation of the contact constraints, and their projection
    after each step.

    Attributes:
        kp: Gain on the drift from the anchored placement [1/s^2].
        kd: Gain on the effector velocity [1/s].
        projection_iterations: Gauss-Newton iterations that move the joints after
            each step so that every effector in contact is back on its anchored
            placement; velocities are left as integrated (0: none; Baumgarte alone).
    """

    kp: float = 2500.0
    kd: float = 100.0
    projection_iterations: int = 1


@dataclass(frozen=True)
class QpSettings:
    """ProxQP settings.

    Attributes:
        eps_abs: Absolute tolerance on the KKT residuals.
        max_iter: Iteration limit.
        regularization: Weight of ||a||^2 in the cost [-].
    """

    eps_abs: float = 1e-7
    max_iter: int = 100
    regularization: float = 1e-6


@dataclass(frozen=True)
class LimitSettings:
    """How URDF limits become acceleration bounds.

    Attributes:
        position_margin: Distance kept from every position limit [rad].
        horizon: The bounds keep q within limits over one step and over this
            horizon at constant acceleration [s].
        velocity_fraction: Fraction of the URDF velocity limit allowed [-].
        effort_fraction: Fraction of the URDF effort limit the joint torques
            of the step may use, with the reference's contact forces
            (``|M_j a + h_j - (J^T f_ref)_j| <= fraction * effort``); 0 leaves
            the torques out of the QP [-].
    """

    position_margin: float = 0.005
    horizon: float = 0.05
    velocity_fraction: float = 1.0
    effort_fraction: float = 0.9


@dataclass(frozen=True)
class SwingShape:
    """Shape of the swing trajectories (see :mod:`wb_ik.swing`).

    Attributes:
        clearance: Apex height above the higher foothold [m].
        lift_fraction: Share of the swing time spent lifting off and, again,
            landing, in (0, 0.5] [-].
    """

    clearance: float = 0.05
    lift_fraction: float = 0.4


@dataclass(frozen=True)
class SwingYield:
    """How the swing task gives way when the CoM lags its reference.

    The swing weight is above the CoM's so that feet land on their marks; on
    plans near the kinematic limits that lets a swing pull the CoM tens of
    millimetres off. Above ``com_error`` the swing weight is scaled by
    (com_error / error)^2, and from ``landing`` of the swing on it returns
    linearly to its full value by touch-down.

    Attributes:
        com_error: CoM error from which the swing yields [m]; 0: never.
        landing: Fraction of each swing from which the full weight returns,
            in [0, 1) [-].
    """

    com_error: float = 0.01
    landing: float = 0.7


@dataclass(frozen=True)
class InitialSettings:
    """First-order IK of :meth:`WholeBodyIk.initial_configuration`.

    Attributes:
        max_iterations: Gauss-Newton iterations at most.
        contact_tolerance: Contact placement error accepted [m, rad].
        com_tolerance: CoM error accepted [m].
        step_tolerance: Converged when no coordinate moves more [rad, m].
        damping: Smallest Levenberg-Marquardt weight on ||dq||^2 [-] (the
            current cost is added to it).

    The CoM, base-orientation and posture errors are weighted by ``weight * kp``
    of the IK's own tasks, so the result is an equilibrium of the IK at rest.
    """

    max_iterations: int = 200
    contact_tolerance: float = 1e-8
    com_tolerance: float = 1e-4
    step_tolerance: float = 1e-9
    damping: float = 1e-4


@dataclass(frozen=True)
class FeasibilityThresholds:
    """Thresholds of :class:`wb_ik.FeasibilityReport` ``success``.

    Attributes:
        com_rms_max: Largest CoM tracking RMS error [m].
        contact_drift_max: Largest slide of a contact point [m].
        touchdown_error_max: Largest distance between a planned contact
            and where the effector landed [m].
        torque_ratio_max: Largest |tau| / effort limit [-].
    """

    com_rms_max: float = 0.01
    contact_drift_max: float = 0.001
    touchdown_error_max: float = 0.005
    torque_ratio_max: float = 1.0


@dataclass(frozen=True)
class DynamicsSettings:
    """Inverse-dynamics QP of :mod:`wb_ik.dynamics` (contact forces and joint
    torques of each IK step).

    Attributes:
        friction_facets: Facets of the pyramid inscribed in each point's
            friction cone [-] (>= 3; 8 keeps 92 % of the cone's radius).
        force_regularization: Weight of ||f||^2 beside ||f - f_planned||^2 [-]:
            keeps the Hessian definite where nothing is planned.
        slack_weight: Weight of the slacks of the base rows and torque limits
            against ||f - f_planned||^2 [-]: a feasible step's slacks are
            ~ |f - f_planned| / slack_weight (then removed, see ``tolerance``);
            at 1e6 and more ProxQP ran to its iteration limit on infeasible steps.
        tolerance: Slacks [N, N m] below which a step is feasible (its forces
            are then corrected onto the base rows exactly), and the torque
            excess [N m] and cone violation [N] accepted with them.
        eps_abs: ProxQP absolute tolerance [N, N m].
        eps_rel: ProxQP relative tolerance [-].
        max_iter: ProxQP iteration limit, outer and inner.
    """

    friction_facets: int = 8
    force_regularization: float = 1e-4
    slack_weight: float = 1e4
    tolerance: float = 0.05
    eps_abs: float = 1e-8
    eps_rel: float = 1e-10
    max_iter: int = 100


@dataclass(frozen=True)
class RobotLimitOverride:
    """Replacement of URDF limits that the URDF gets wrong.

    Attributes:
        effort_limit: Effort limit of every actuated joint [N m], or None.
        velocity_limit: Velocity limit of every actuated joint [rad/s], or None.
    """

    effort_limit: float | None = None
    velocity_limit: float | None = None


@dataclass(frozen=True)
class IkSettings:
    """Everything the whole-body IK reads from ``config/ik.yaml``."""

    qp: QpSettings = field(default_factory=QpSettings)
    com: TaskGains = field(default_factory=lambda: TaskGains(10000.0, 25.0, 10.0))
    angular_momentum: TaskGains = field(default_factory=lambda: TaskGains(10.0, 0.0, 10.0))
    trunk: TaskGains = field(default_factory=lambda: TaskGains(10.0, 100.0, 20.0))
    posture: TaskGains = field(default_factory=lambda: TaskGains(0.1, 25.0, 10.0))
    swing: TaskGains = field(default_factory=lambda: TaskGains(10000.0, 900.0, 60.0))
    contact: ContactGains = field(default_factory=ContactGains)
    limits: LimitSettings = field(default_factory=LimitSettings)
    swing_shape: SwingShape = field(default_factory=SwingShape)
    swing_yield: SwingYield = field(default_factory=SwingYield)
    initial_configuration: InitialSettings = field(default_factory=InitialSettings)
    feasibility: FeasibilityThresholds = field(default_factory=FeasibilityThresholds)
    dynamics: DynamicsSettings = field(default_factory=DynamicsSettings)
    robots: dict[str, RobotLimitOverride] = field(default_factory=dict)

    @classmethod
    def from_yaml(cls, path: str | Path = DEFAULT_PATH) -> "IkSettings":
        """Read and validate the settings file.

        Args:
            path: YAML file; default ``config/ik.yaml``.

        Raises:
            ConfigError: Missing file, unknown key or invalid value.
        """
        path = Path(path)
        if not path.is_file():
            raise ConfigError(str(path), "file", "no such file")
        return cls.from_dict(yaml.safe_load(path.read_text()) or {}, str(path))

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str = "<dict>") -> "IkSettings":
        """Settings from the parsed YAML; omitted sections keep defaults.

        Raises:
            ConfigError: Unknown key or invalid value.
        """
        defaults = cls()
        sections: dict[str, Any] = {}
        for item in fields(cls):
            if item.name == "robots" or item.name not in data:
                continue
            sections[item.name] = _section(type(getattr(defaults, item.name)), data[item.name],
                                           item.name, source)
        unknown = set(data) - {item.name for item in fields(cls)}
        if unknown:
            raise ConfigError(source, ", ".join(sorted(unknown)), "unknown section")
        robots = {name: _section(RobotLimitOverride, value, f"robots.{name}", source)
                  for name, value in (data.get("robots") or {}).items()}
        settings = cls(**sections, robots=robots)
        settings.validate(source)
        return settings

    @property
    def fingerprint(self) -> str:
        """``IK_REVISION`` and a digest of every setting: equal fingerprints
        give equal motions from equal plans (``dynamics`` is left out: it
        computes forces and torques of a motion, it does not change it)."""
        settings = asdict(self)
        del settings["dynamics"]
        digest = hashlib.sha256(json.dumps(settings, sort_keys=True, default=str).encode()).hexdigest()
        return f"r{IK_REVISION}-{digest[:12]}"

    def validate(self, source: str = "<settings>") -> None:
        """Check ranges.

        Raises:
            ConfigError: The first invalid value.
        """
        for name in ("com", "angular_momentum", "trunk", "posture", "swing"):
            gains: TaskGains = getattr(self, name)
            if min(gains.weight, gains.kp, gains.kd) < 0:
                raise ConfigError(source, name, "weight, kp and kd must be >= 0")
        if min(self.contact.kp, self.contact.kd, self.contact.projection_iterations) < 0:
            raise ConfigError(source, "contact", "kp, kd and projection_iterations must be >= 0")
        if self.qp.eps_abs <= 0 or self.qp.max_iter < 1 or self.qp.regularization <= 0:
            raise ConfigError(source, "qp", "eps_abs > 0, max_iter >= 1, regularization > 0")
        if self.limits.position_margin < 0 or self.limits.horizon <= 0 \
                or not 0 < self.limits.velocity_fraction <= 1 or not 0 <= self.limits.effort_fraction <= 1:
            raise ConfigError(source, "limits",
                              "position_margin >= 0, horizon > 0, velocity_fraction in (0, 1], "
                              "effort_fraction in [0, 1]")
        if self.swing_shape.clearance < 0 or not 0 < self.swing_shape.lift_fraction <= 0.5:
            raise ConfigError(source, "swing_shape", "clearance >= 0, lift_fraction in (0, 0.5]")
        if self.swing_yield.com_error < 0 or not 0 <= self.swing_yield.landing < 1:
            raise ConfigError(source, "swing_yield", "com_error >= 0, landing in [0, 1)")
        init = self.initial_configuration
        if init.max_iterations < 1 or min(init.contact_tolerance, init.com_tolerance, init.step_tolerance,
                                          init.damping) <= 0:
            raise ConfigError(source, "initial_configuration",
                              "max_iterations >= 1; tolerances and damping > 0")
        dynamics = self.dynamics
        if dynamics.friction_facets < 3 or dynamics.max_iter < 1 or min(
                dynamics.force_regularization, dynamics.slack_weight, dynamics.tolerance, dynamics.eps_abs) <= 0 \
                or dynamics.eps_rel < 0:
            raise ConfigError(source, "dynamics", "friction_facets >= 3, max_iter >= 1; weights and "
                              "tolerances > 0")
        for name, override in self.robots.items():
            for value in (override.effort_limit, override.velocity_limit):
                if value is not None and value <= 0:
                    raise ConfigError(source, f"robots.{name}", "limits must be > 0")


def _section(kind: type, data: Any, name: str, source: str):
    if not isinstance(data, dict):
        raise ConfigError(source, name, "must be a mapping")
    known = {item.name: item.type for item in fields(kind)}
    unknown = set(data) - set(known)
    if unknown:
        raise ConfigError(source, f"{name}.{sorted(unknown)[0]}", "unknown key")
    values = {}
    for key, value in data.items():
        try:
            values[key] = None if value is None else (int(value) if known[key] == "int" else float(value))
        except (TypeError, ValueError):
            raise ConfigError(source, f"{name}.{key}", f"not a number: {value!r}") from None
    return kind(**values)
