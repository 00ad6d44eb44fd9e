"""The ROS parameters of the lpg and ik nodes: ranges, descriptions and the
check of a proposed value (ROS-free, but for :func:`declare`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import TYPE_CHECKING, Any

from ..ocp.settings import CONTROLS, OcpSettings

if TYPE_CHECKING:
    from rclpy.node import Node

    from contact_planner import PlannerSettings

    from wb_ik import IkSettings

Value = bool | int | float | str

OCP_PREFIX = "ocp."
"""The lpg's OCP weights are ``ocp.<OcpSettings field>``."""
IK_PREFIX = "ik."
"""The ik's gains are ``ik.<IkSettings section>.<field>``."""
IK_GAINS = {"com": ("weight", "kp", "kd"), "angular_momentum": ("weight", "kd"),
            "trunk": ("weight", "kp", "kd"), "posture": ("weight", "kp", "kd"),
            "swing": ("weight", "kp", "kd"), "contact": ("kp", "kd", "projection_iterations")}
"""The IkSettings fields a user tunes (the angular-momentum task has no kp)."""
IK_UNITS = {"weight": "-", "kp": "1/s^2", "kd": "1/s", "projection_iterations": "-"}


@dataclass(frozen=True)
class ParameterSpec:
    """One declared parameter.

    Attributes:
        name: Parameter name.
        default: Value when nothing overrides it (its type is the parameter's).
        description: What it is.
        unit: Its unit ('' for none, ``-`` for a pure number).
        applied: When a change takes effect ('' with ``read_only``).
        low: Smallest value of a number (None: no range).
        high: Largest value (``inf``: any finite one).
        open_low: ``low`` itself is refused.
        choices: Allowed strings (empty: any).
        read_only: Fixed once the node runs.
    """

    name: str
    default: Value
    description: str
    unit: str = ""
    applied: str = ""
    low: float | None = None
    high: float = math.inf
    open_low: bool = False
    choices: tuple[str, ...] = ()
    read_only: bool = False

    @property
    def range_text(self) -> str:
        """The range as the docs and the refusals write it, e.g. ``(0, 1000]``."""
        if self.choices:
            return "|".join(self.choices)
        if self.low is None:
            return ""
        return f"{'(' if self.open_low else '['}{self.low:g}, {self.high:g}{')' if math.isinf(self.high) else ']'}"

    def problem(self, value: Any) -> str:
        """Why ``value`` cannot be this parameter's ('' when it can)."""
        if self.choices and value not in self.choices:
            return f"{self.name} must be {self.range_text}, got {value!r}"
        if self.low is not None:
            number = isinstance(value, (int, float)) and not isinstance(value, bool)
            if not (number and math.isfinite(value) and value <= self.high
                    and (value > self.low if self.open_low else value >= self.low)):
                unit = f" {self.unit}" if self.unit not in ("", "-") else ""
                return f"{self.name} must be in {self.range_text}{unit}, got {value!r}"
        return ""

    @property
    def full_description(self) -> str:
        """The descriptor's text: what, unit, range, when applied."""
        text = self.description + (f" [{self.unit}]" if self.unit else "")
        if self.range_text:
            text += f"; {self.range_text}"
        return text + (f"; applied at the {self.applied}" if self.applied else "; read-only")


def lpg_specs(settings: OcpSettings) -> list[ParameterSpec]:
    """The lpg node's parameters; ``control`` and the ``ocp.`` weights default
    to ``settings`` (``config/ocp.yaml``)."""
    plan = "next plan activation"
    specs = [
        ParameterSpec("rate", 100.0, "Tick rate of the timer, and the period a tick's reference stands for",
                      "Hz", "next tick (the timer is re-created)", 0.0, 1000.0, open_low=True),
        ParameterSpec("horizon", 2.0, "Receding-horizon length", "s", plan, 0.0, 10.0, open_low=True),
        ParameterSpec("control", settings.control, "OCP control: forces (point forces in Lorentz cones) "
                      "or wrench (6D wrench in the quadratic CWC)", "", plan, choices=CONTROLS),
        ParameterSpec("robot", "talos", "Robot until a sequence names another", read_only=True),
        ParameterSpec("closed_loop", False, "Re-plan from centroidal_state_measured", read_only=True),
        ParameterSpec("compiled", False, "Compiled NLP functions (interpreted, with a warning, "
                      "without a C compiler)", read_only=True),
        ParameterSpec("world_frame", "world", "Frame of the outputs", read_only=True),
        ParameterSpec("use_timer", True, "Tick from a timer on the node's clock (false: the owner calls tick)",
                      read_only=True),
    ]
    for item in fields(OcpSettings):
        if item.name.startswith("weight_"):
            specs.append(ParameterSpec(OCP_PREFIX + item.name, float(getattr(settings, item.name)),
                                       f"OCP cost weight OcpSettings.{item.name}", "-", plan, 0.0))
    return specs


def contact_sequence_specs(settings: OcpSettings) -> list[ParameterSpec]:
    """The contact_sequence node's parameters; ``horizon`` and ``control``
    mirror the lpg's (the node follows the lpg's values, see the node)."""
    plan = "next plan admitted"
    return [
        ParameterSpec("robot", "talos", "The robot the suite runs; a plan naming another is refused",
                      read_only=True),
        ParameterSpec("scenario", "", "Scenario name or YAML path admitted at start ('': none)", read_only=True),
        ParameterSpec("world_frame", "world", "header.frame_id of the sequences, and the only frame plans may "
                      "name", read_only=True),
        ParameterSpec("start_delay", 0.0, "Time from admitting a plan to its start (separate processes: about "
                      "1 s, so that every node has the plan before it starts)", "s", plan, 0.0, 60.0),
        ParameterSpec("horizon", 2.0, "The lpg's receding horizon, for the check of contact switches per "
                      "window (follows the lpg's parameter)", "s", plan, 0.0, 10.0, open_low=True),
        ParameterSpec("control", settings.control, "The lpg's OCP control, for the centroidal cone check of "
                      "wrench plans (follows the lpg's parameter)", "", plan, choices=CONTROLS),
        ParameterSpec("lpg_node", "/lpg", "The lpg node whose horizon and control this node follows",
                      read_only=True),
    ]


def contact_planner_specs() -> list[ParameterSpec]:
    """The contact_planner node's parameters (fixed once it runs)."""
    return [
        ParameterSpec("robot", "talos", "The robot to plan for", read_only=True),
        ParameterSpec("world_frame", "world", "The only frame terrains and goals may name ('' counts as it)",
                      read_only=True),
        ParameterSpec("reach_mass", 0.9, "Probability mass of the proxy's region that bounds each foot's reach",
                      "-", low=0.0, high=1.0, open_low=True, read_only=True),
        ParameterSpec("max_steps", 24, "Most steps of a plan", "-", low=1, high=200, read_only=True),
        *[ParameterSpec(f"{name}_duration", default, f"{name.capitalize()} phase of the plans", "s", low=0.0,
                        high=60.0, open_low=True, read_only=True)
          for name, default in (("initial", 1.0), ("swing", 0.8), ("support", 0.2), ("final", 1.0))],
    ]


def planner_settings(values: dict[str, Value]) -> "PlannerSettings":
    """The PlannerSettings of the contact_planner node's parameter ``values``."""
    from contact_planner import PlannerSettings, Timing  # only the planner's node pays for its imports

    timing = Timing(*(float(values[f"{name}_duration"]) for name in ("initial", "swing", "support", "final")))
    return PlannerSettings(max_steps=int(values["max_steps"]), timing=timing)


IK_STEP = "next IK step"


def ik_node_specs() -> list[ParameterSpec]:
    """The ik node's own parameters (``ik_config`` gives the gains' defaults)."""
    return [
        ParameterSpec("robot", "talos", "Robot until a sequence names another", read_only=True),
        ParameterSpec("ik_config", "", "YAML file of IkSettings ('': config/ik.yaml)", read_only=True),
        ParameterSpec("rate", 100.0, "Expected reference rate: the first step and a step after an outage "
                      "integrate over 1 / rate", "Hz", IK_STEP, 0.0, 1000.0, open_low=True),
        ParameterSpec("max_step", 0.005, "Longest IK integration step; a longer gap is split", "s", IK_STEP,
                      0.0, 0.1, open_low=True),
        ParameterSpec("world_frame", "world", "Frame of the outputs", read_only=True),
    ]


def ik_gain_specs(settings: IkSettings) -> list[ParameterSpec]:
    """The ik node's ``ik.`` gains, defaulting to ``settings``."""
    specs = []
    for section, names in IK_GAINS.items():
        gains = getattr(settings, section)
        for name in names:
            value = getattr(gains, name)
            integer = isinstance(value, int)
            specs.append(ParameterSpec(f"{IK_PREFIX}{section}.{name}", value, f"IK gain IkSettings.{section}.{name}",
                                       IK_UNITS[name], IK_STEP, 0.0, 10.0 if integer else math.inf))
    return specs


def ik_settings_with(settings: IkSettings, changes: dict[str, Value]) -> IkSettings:
    """``settings`` with ``ik.<section>.<field>`` values; validated.

    Raises:
        ConfigError: The settings it gives are invalid.
    """
    sections: dict[str, dict[str, Value]] = {}
    for name, value in changes.items():
        section, field = name[len(IK_PREFIX):].split(".")
        sections.setdefault(section, {})[field] = value
    updated = replace(settings, **{section: replace(getattr(settings, section), **values)
                                   for section, values in sections.items()})
    updated.validate("ik parameters")
    return updated


def ocp_settings_with(settings: OcpSettings, values: dict[str, Value]) -> OcpSettings:
    """``settings`` with the lpg parameters among ``values`` that are OCP
    settings (``control``, ``compiled``, ``ocp.weight_*``); the others are ignored.

    Raises:
        ConfigError: The settings they give are invalid.
    """
    changes = {name[len(OCP_PREFIX):]: value for name, value in values.items() if name.startswith(OCP_PREFIX)}
    changes.update({name: values[name] for name in ("control", "compiled") if name in values})
    return replace(settings, **changes)


def declare(node: Node, specs: list[ParameterSpec]) -> dict[str, Value]:
    """Declare ``specs`` on ``node`` with descriptors (description, range,
    read-only); returns their values (overrides and --params-file applied)."""
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

    values = {}
    for spec in specs:
        descriptor = ParameterDescriptor(description=spec.full_description, read_only=spec.read_only)
        if spec.choices:
            descriptor.additional_constraints = f"one of {spec.range_text}"
        if spec.low is not None and isinstance(spec.default, int):
            descriptor.integer_range = [IntegerRange(from_value=int(spec.low), to_value=int(spec.high), step=1)]
        elif spec.low is not None:
            descriptor.floating_point_range = [FloatingPointRange(from_value=spec.low, to_value=spec.high)]
        values[spec.name] = node.declare_parameter(spec.name, spec.default, descriptor).value
    return values


def refusal(specs: list[ParameterSpec], changes: dict[str, Value]) -> str:
    """Why a set of ``changes`` is refused: the first value out of its
    parameter's range or choices ('' when every one fits)."""
    by_name = {spec.name: spec for spec in specs}
    for name, value in changes.items():
        reason = by_name[name].problem(value) if name in by_name else ""
        if reason:
            return reason
    return ""
