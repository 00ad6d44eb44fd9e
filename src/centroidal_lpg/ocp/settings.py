"""Typed settings of the centroidal OCP."""

from __future__ import annotations

from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ..exceptions import ConfigError
from ..robot import CONFIG_DIR

DEFAULT_PATH = CONFIG_DIR / "ocp.yaml"
"""The repository's ``config/ocp.yaml``."""
CONTROLS = ("forces", "wrench")
SOLVERS = ("fatrop", "ipopt")
TUNED_ALPHA = "tuned"


def _is_number(value: Any) -> bool:
    """A real number, not a bool (YAML's ``yes`` would otherwise be 1)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool)


_KINDS = {"float": _is_number, "int": lambda value: isinstance(value, int) and not isinstance(value, bool),
          "str": lambda value: isinstance(value, str), "bool": lambda value: isinstance(value, bool)}
"""Type checks of the fields with a plain annotation (``from __future__
import annotations`` keeps it a string); the others are checked by value."""


@dataclass(frozen=True)
class OcpSettings:
    """Settings of the centroidal OCP (paper eq. 20). The measurements behind
    the defaults: docs/ocp.md, "Why the defaults".

    Attributes:
        control: ``forces`` (one 3D force per contact point, Lorentz cones)
            or ``wrench`` (6D centroidal wrench in the quadratic CWC: the
            pipeline's default).
        weight_com_acceleration: w_c in w_c ||ddc||^2 [s^4/m^2 per s].
        weight_angular_momentum_rate: w_L in w_L ||dL/m||^2 (per unit mass).
        weight_angular_momentum: Weight of ||L/m||^2 [s/m^4 per s] (trapezoid
            on each interval): the rate term alone lets L build up. 10, as
            Table II (``DebrisConfig.weight_angular_momentum``).
        weight_proxy: Weight of -sum_i log p_i(c) (kinematic proxy). Table II
            uses 10 (``DebrisConfig.weight_proxy``), not the default.
        weight_force_regularization: Weight of sum ||f_hat||^2 (forces only;
            it selects one force distribution among the equivalent ones).
        weight_control_rate: Weight of ||du/dt||^2 in weight units (keeps
            forces and wrenches smooth).
        weight_rest: Weight of the at-rest penalty ||dc||^2 + ||L/m||^2 +
            ||ddc||^2 on every node from the end of the sequence on (eq. 20e).
        wrench_cone: Cone of the wrench control: ``quadratic`` (the paper's
            CWC approximation, Sec. IV) or ``linear`` (LWC: double-description
            facets, for the paper's Table II comparison).
        linear_cone_rows: Facet rows reserved per phase for ``linear``.
        proxy_nodes: Quadrature of the proxy integral on each interval:
            ``gauss`` (the Gauss-Legendre nodes) or ``midpoint`` (one
            evaluation at the exact mid-interval CoM).
        proxy_mode: ``product`` (eq. 12, sum of log-densities) or ``min``.
        cwc_alpha: Inner scaling of the quadratic CWC: a number (paper used
            0.3) or ``tuned``, the paper's on-line dichotomy per phase
            (Sec. IV-C, ``cwc.tune_alpha``) between the certified alpha
            (about 1/5) and 1/sqrt(5).
        cone_smoothing: epsilon of the smooth cones, in weight units: a force
            satisfies mu f_n >= sqrt(||f_t||^2 + eps^2), inside the cone.
        intervals_per_second: Shooting intervals per second of motion.
        min_intervals_per_phase: At least this many intervals per phase.
        quadrature_nodes: Gauss-Legendre nodes per interval (3 integrates the
            angular momentum exactly; more only refines the cost integrals).
        solver: NLP solver (``fatrop`` or ``ipopt``), chosen by
            tests/benchmarks/bench_ocp.py.
        max_iterations: Iteration cap of one solve.
        tolerance: Overall KKT tolerance of the solver (1e-4, by measurement).
        barrier_init_warm: The same for warm-started solves (receding
            horizon); ``None`` for the measured default (``warm_barrier``).
        solver_warm: NLP solver of warm-started solves (receding horizon;
            the first tick and the cold retry use ``solver``); ``None`` for
            the measured default (``warm_solver_name``).
        compiled: Evaluate the NLP's functions (Hessian of the Lagrangian,
            Jacobians) as C compiled once per problem size and cached
            (:mod:`.compiled`) instead of CasADi's SX virtual machine, at the
            price of one gcc run the first time a size is built on a machine.
        barrier_init: Initial barrier parameter of the interior-point
            solver; ``None`` for the measured default (``initial_barrier``).
        duration_bounds: ``None`` (the phase durations are parameters, the
            default) or ``(low, high)``: each phase's duration becomes a
            decision variable between ``low`` and ``high`` times its nominal
            duration in the sequence (paper eq. 20, Delta t_s). Relative
            bounds, so one setting fits every sequence; the at-rest tail
            after the sequence keeps its length. Offline solves only
            (:class:`~centroidal_lpg.mpc.RecedingHorizon` rejects it).
        keep_total_duration: With ``duration_bounds``, keep the sum of the
            phase durations at its nominal value, so the solver only
            redistributes time among the phases.
        friction_margin: Fraction [-] of every contact's friction the plan
            leaves unused: every cone the OCP builds (point-force cones, the
            quadratic CWC, the LWC, the exact cones of the force distribution
            and of the alpha tuning) uses mu_eff = (1 - margin) mu
            (``effective_friction``), so no planned force needs more than
            1 - margin of the friction the plan declares. 0.1 by default: the
            robot's force tracking and the contacts' real mu both err.
        max_body_rate: omega_max [rad/s] of the angular-momentum bound
            ||L|| <= L_max = lambda_max(I_G) omega_max at every node but the
            first (fixed by x0), I_G the robot's composite (locked) inertia
            about its CoM in its reference posture (Pinocchio ``ccrba``; TALOS:
            lambda_max = 16.3 kg m^2); ``None``: no bound. L_max is the
            momentum of the whole robot, frozen in its reference posture,
            turning at omega_max about its principal axis of largest inertia:
            bounding the norm keeps it independent of the robot's heading
            (about the vertical, whose inertia is 3.7 kg m^2 for TALOS, it
            allows 4.5 omega_max). 0.3 rad/s (TALOS: L_max = 4.9 kg m^2/s).
        rest_centred: The at-rest penalty (``weight_rest``) also pulls the
            CoM's horizontal position onto the centre of the final phase's
            feet (the mean of their positions; every contact's if it has no
            foot), so the robot ends at rest on both feet evenly, not
            wherever the motion stopped. A term of the rest penalty in [m^2],
            weighted by ``weight_rest``.
        landing_ramp_s: Time [s] over which a landing contact's force ramps
            in from 0 at its touch-down (the OCP module docstring: at a node
            tau [s] after the touch-down it carries at most rho = tau /
            ``landing_ramp_s`` of its full share); 0 lets it carry at once.
            0.1 s is one nominal shooting interval at 10 intervals/s: the
            force's first-order hold already grew over the first interval
            after a touch-down node; the ramp makes every window (a receding
            horizon starts one anywhere in a phase) keep that ramp.
    """

    control: str = "wrench"
    weight_com_acceleration: float = 10.0
    weight_angular_momentum_rate: float = 10.0
    weight_angular_momentum: float = 1000.0
    weight_proxy: float = 1.0
    weight_force_regularization: float = 1e-2
    weight_control_rate: float = 1e-3
    weight_rest: float = 1e4
    wrench_cone: str = "quadratic"
    linear_cone_rows: int = 160
    proxy_mode: str = "product"
    proxy_nodes: str = "midpoint"
    cwc_alpha: float | str = 0.3
    cone_smoothing: float = 1e-2
    intervals_per_second: float = 10.0
    min_intervals_per_phase: int = 2
    quadrature_nodes: int = 3
    solver: str = "fatrop"
    max_iterations: int = 200
    tolerance: float = 1e-4
    barrier_init: float | None = None
    barrier_init_warm: float | None = None
    solver_warm: str | None = None
    compiled: bool = False
    duration_bounds: tuple[float, float] | None = None
    keep_total_duration: bool = False
    landing_ramp_s: float = 0.1
    friction_margin: float = 0.1
    max_body_rate: float | None = 0.3
    rest_centred: bool = True

    def __post_init__(self) -> None:
        for item in fields(self):
            check = _KINDS.get(item.type)
            value = getattr(self, item.name)
            if check is not None and not check(value):
                raise ConfigError("OcpSettings", item.name, f"{value!r} is not a {item.type}")
        if self.duration_bounds is not None:
            bounds = tuple(float(b) for b in self.duration_bounds)
            if len(bounds) != 2 or not 0.0 < bounds[0] <= bounds[1] < float("inf"):
                raise ConfigError("OcpSettings", "duration_bounds",
                                  f"{self.duration_bounds} is not (low, high) with 0 < low <= high")
            object.__setattr__(self, "duration_bounds", bounds)  # YAML gives a list
        elif self.keep_total_duration:
            raise ConfigError("OcpSettings", "keep_total_duration", "needs duration_bounds")
        if self.control not in CONTROLS:
            raise ConfigError("OcpSettings", "control", f"'{self.control}' is not one of {CONTROLS}")
        if self.solver not in SOLVERS:
            raise ConfigError("OcpSettings", "solver", f"'{self.solver}' is not one of {SOLVERS}")
        if self.solver_warm is not None and self.solver_warm not in SOLVERS:
            raise ConfigError("OcpSettings", "solver_warm", f"{self.solver_warm!r} is not one of {SOLVERS}")
        if self.wrench_cone not in ("quadratic", "linear"):
            raise ConfigError("OcpSettings", "wrench_cone", f"'{self.wrench_cone}' is not quadratic/linear")
        if self.proxy_mode not in ("product", "min"):
            raise ConfigError("OcpSettings", "proxy_mode", f"'{self.proxy_mode}' is not product/min")
        if self.proxy_nodes not in ("gauss", "midpoint"):
            raise ConfigError("OcpSettings", "proxy_nodes", f"'{self.proxy_nodes}' is not gauss/midpoint")
        if self.cwc_alpha != TUNED_ALPHA and not (_is_number(self.cwc_alpha) and 0.0 < self.cwc_alpha <= 1.0):
            raise ConfigError("OcpSettings", "cwc_alpha", f"{self.cwc_alpha!r} is neither in (0, 1] nor '{TUNED_ALPHA}'")
        for weight in fields(self):
            value = getattr(self, weight.name)
            if weight.name.startswith("weight_") and not (_is_number(value) and 0.0 <= value < float("inf")):
                raise ConfigError("OcpSettings", weight.name, f"{value!r} is not a finite weight >= 0")
        if not 0.0 <= self.landing_ramp_s < float("inf"):
            raise ConfigError("OcpSettings", "landing_ramp_s", f"{self.landing_ramp_s!r} is not a finite time >= 0")
        if not (_is_number(self.friction_margin) and 0.0 <= self.friction_margin < 1.0):
            raise ConfigError("OcpSettings", "friction_margin", f"{self.friction_margin!r} is not in [0, 1)")
        if self.max_body_rate is not None and not (_is_number(self.max_body_rate)
                                                   and 0.0 < self.max_body_rate < float("inf")):
            raise ConfigError("OcpSettings", "max_body_rate", f"{self.max_body_rate!r} is not a positive rate")
        if self.barrier_init is not None and not (_is_number(self.barrier_init)
                                                  and 0.0 < self.barrier_init < float("inf")):
            raise ConfigError("OcpSettings", "barrier_init", f"{self.barrier_init!r} is not a positive number")
        if self.barrier_init_warm is not None and not (_is_number(self.barrier_init_warm)
                                                       and 0.0 < self.barrier_init_warm < float("inf")):
            raise ConfigError("OcpSettings", "barrier_init_warm",
                              f"{self.barrier_init_warm!r} is not a positive number")

    @property
    def initial_barrier(self) -> float:
        """``barrier_init``, or by default 1e-3, and 3e-3 for forces with
        fatrop (ipopt keeps 1e-3: the debris benchmark's FWC runs were made
        with it)."""
        if self.barrier_init is not None:
            return self.barrier_init
        return 3e-3 if self.control == "forces" and self.solver == "fatrop" else 1e-3

    @property
    def warm_solver_name(self) -> str:
        """``solver_warm``, or by default ipopt for forces and ``solver``
        otherwise: ipopt starts from the shifted primal and dual iterate
        (``CentroidalOcp.shift_duals``), fatrop 1.1.8 re-initialises the
        multipliers of every solve."""
        if self.solver_warm is not None:
            return self.solver_warm
        return "ipopt" if self.control == "forces" else self.solver

    @property
    def warm_barrier(self) -> float:
        """``barrier_init_warm``, or by default 1e-5, and 1e-3 for forces on
        fatrop (``warm_solver_name``)."""
        if self.barrier_init_warm is not None:
            return self.barrier_init_warm
        return 1e-3 if self.control == "forces" and self.warm_solver_name == "fatrop" else 1e-5

    def effective_friction(self, mu: float | np.ndarray) -> float | np.ndarray:
        """mu_eff = (1 - ``friction_margin``) mu [-]: the friction of every
        cone the OCP builds from a contact's declared ``mu``."""
        return (1.0 - self.friction_margin) * mu

    @classmethod
    def from_yaml(cls, path: Path | str = DEFAULT_PATH, **overrides: Any) -> "OcpSettings":
        """Settings from a YAML file, then ``overrides``; omitted keys keep the
        dataclass defaults (which equal ``config/ocp.yaml``).

        Raises:
            ConfigError: Missing or unparsable file, not a mapping, unknown
                key or invalid value (named with the file).
        """
        path = Path(path)
        if not path.is_file():
            raise ConfigError(str(path), "file", "no such file")
        try:
            data = yaml.safe_load(path.read_text())
        except yaml.YAMLError as error:
            raise ConfigError(str(path), "file", f"not YAML: {error}") from None
        if data is None:
            data = {}
        if not isinstance(data, dict):
            raise ConfigError(str(path), "file", f"must be a mapping of settings, got {type(data).__name__}")
        known = {f.name for f in fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise ConfigError(str(path), ", ".join(sorted(unknown)), "unknown setting")
        data.update(overrides)
        try:
            return cls(**data)
        except ConfigError as error:
            raise ConfigError(str(path), error.key, error.reason) from None
