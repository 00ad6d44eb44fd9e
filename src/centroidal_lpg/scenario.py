"""Scenarios: a contact plan in YAML (``config/scenarios/<name>.yaml``).

Two forms, both ROS-free and both accepted by the contact_sequence node:

* explicit: ``phases: [{duration, contacts: {effector: placement}}]``;
* compact footsteps: ``start: {effector: placement}`` and ``steps: [{effector,
  xyz, rpy | break: true, swing_duration, support_duration}]``, expanded by
  :func:`centroidal_lpg.contacts.expand_steps` with the scenario's default
  timings.

A placement is ``{xyz: [x, y, z], rpy: [roll, pitch, yaw]}`` or
``{xyz, quaternion: [x, y, z, w]}`` in the world frame [m, rad]; ``mu``
optionally overrides the robot's friction coefficient.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from .contacts import (ContactPatch, ContactPhase, ContactSequence, Step, expand_steps,
                       rotation_from_quaternion, rotation_from_rpy, validate_sequence)
from .exceptions import PlanError
from .robot import CONFIG_DIR, load_robot_config


@dataclass(frozen=True)
class Box:
    """Terrain geometry for display: an oriented box.

    Attributes:
        center_world: Box centre [m], shape (3,).
        rotation_world: Box orientation, shape (3, 3).
        size: Full extents along the box axes [m], shape (3,).
    """

    center_world: np.ndarray
    rotation_world: np.ndarray
    size: np.ndarray


@dataclass(frozen=True)
class Scenario:
    """A named contact plan with its terrain.

    Attributes:
        name: Scenario name.
        description: One line for people.
        sequence: The validated contact sequence.
        terrain: Boxes for display (stones, stairs, handrail).
    """

    name: str
    description: str
    sequence: ContactSequence
    terrain: tuple[Box, ...] = field(default_factory=tuple)


def patch_from_dict(effector: str, data: dict[str, Any], where: str = "") -> ContactPatch:
    """Contact patch from ``{xyz, rpy | quaternion, mu}``.

    Raises:
        PlanError: Missing or malformed fields.
    """
    try:
        position = np.asarray(data["xyz"], dtype=float).reshape(3)
    except (KeyError, TypeError, ValueError) as error:
        raise PlanError("bad_field", f"placement needs xyz: [x, y, z] ({error})", field=where) from None
    if "quaternion" in data:
        quat = np.asarray(data["quaternion"], dtype=float).reshape(4)
        norm = float(np.linalg.norm(quat))
        if not np.isfinite(norm) or abs(norm - 1.0) > 1e-3:
            raise PlanError("bad_quaternion", f"quaternion norm is {norm}, not 1", field=where)
        rotation = rotation_from_quaternion(*quat)
    else:
        rotation = rotation_from_rpy(*np.asarray(data.get("rpy", [0.0, 0.0, 0.0]), dtype=float).reshape(3))
    return ContactPatch(effector, position, rotation, float(data.get("mu", 0.0)))


def sequence_from_dict(data: dict[str, Any], plan_id: int = 0) -> ContactSequence:
    """Unvalidated contact sequence from a scenario dict (either form)."""
    robot = str(data.get("robot", "talos"))
    if "phases" in data:
        phases = []
        for index, phase in enumerate(data["phases"]):
            contacts = tuple(patch_from_dict(name, placement, f"phases[{index}].contacts.{name}")
                             for name, placement in (phase.get("contacts") or {}).items())
            phases.append(ContactPhase(float(phase["duration"]), contacts))
        return ContactSequence(robot, tuple(phases), plan_id)
    if "start" not in data:
        raise PlanError("bad_field", "a plan needs 'phases' or 'start' + 'steps'")
    swing = float(data.get("swing_duration", 0.8))
    support = float(data.get("support_duration", 0.2))
    start = [patch_from_dict(name, placement, f"start.{name}") for name, placement in data["start"].items()]
    steps = []
    for index, step in enumerate(data.get("steps", [])):
        patch = None if step.get("break", False) else patch_from_dict(step["effector"], step, f"steps[{index}]")
        steps.append(Step(step["effector"], patch, float(step.get("swing_duration", swing)),
                          float(step.get("support_duration", support))))
    return expand_steps(robot, start, steps, float(data.get("initial_duration", 1.0)),
                        float(data.get("final_duration", 1.0)), plan_id)


def terrain_from_dict(items: list[dict[str, Any]]) -> tuple[Box, ...]:
    """Display boxes from ``[{xyz, rpy, size}]``."""
    return tuple(Box(np.asarray(b["xyz"], dtype=float), rotation_from_rpy(*b.get("rpy", [0, 0, 0])),
                     np.asarray(b["size"], dtype=float)) for b in items)


def scenario_from_dict(data: dict[str, Any], name: str = "plan", plan_id: int = 0) -> Scenario:
    """Validated scenario from a dict (the parsed YAML)."""
    sequence = sequence_from_dict(data, plan_id)
    config = load_robot_config(sequence.robot)
    sequence = validate_sequence(sequence, tuple(config.effectors), config.reach, config.default_friction)
    return Scenario(str(data.get("name", name)), str(data.get("description", "")), sequence,
                    terrain_from_dict(data.get("terrain", [])))


def scenario_path(name: str) -> Path:
    """Path of a scenario given by name or by path."""
    path = Path(name)
    if path.suffix in (".yaml", ".yml") and path.is_file():
        return path
    return CONFIG_DIR / "scenarios" / f"{name}.yaml"


DEBRIS_NAME = re.compile(r"debris_(simple|difficult)_(\d+)")
"""Name of a debris crossing of the Table II benchmark: ``debris_<set>_<seed>``."""


def scenario_data(name: str) -> dict[str, Any]:
    """The scenario dict (parsed YAML) of ``config/scenarios/<name>.yaml`` or a YAML path.

    ``debris_<set>_<seed>`` (e.g. ``debris_difficult_31``) is the crossing of
    that seed in the debris benchmark, with its settings (``DebrisConfig``:
    timing, friction, stones), so any row of Table II can be run through the
    pipeline and recorded.

    Raises:
        PlanError: No such scenario (``bad_field``, field ``scenario``).
    """
    path = scenario_path(name)
    if path.is_file():
        return yaml.safe_load(path.read_text())
    debris = DEBRIS_NAME.fullmatch(str(name))
    if debris:
        from .experiments.debris import debris_crossing_dict
        from .experiments.debris_run import DebrisConfig

        config = DebrisConfig()
        return debris_crossing_dict(debris.group(1), int(debris.group(2)), config.timing, config.friction,
                                    config.stones)
    known = sorted(p.stem for p in (CONFIG_DIR / "scenarios").glob("*.yaml"))
    raise PlanError("bad_field", f"no scenario '{name}' (known: {', '.join(known)}, "
                    "or debris_<simple|difficult>_<seed>)", field="scenario")


def load_scenario(name: str, plan_id: int = 0) -> Scenario:
    """Load a scenario (see :func:`scenario_data`) and validate it."""
    return scenario_from_dict(scenario_data(name), scenario_path(name).stem, plan_id)
