"""Exceptions raised by centroidal_lpg; each carries the data that explains it."""

from __future__ import annotations


class LpgError(Exception):
    """Base class of every error raised by this package."""


class PlanError(LpgError):
    """A contact plan is malformed or infeasible.

    Attributes:
        reason: Machine-readable kind (``empty_plan``, ``non_finite``,
            ``bad_duration``, ``unknown_effector``, ``bad_quaternion``,
            ``unreachable``, ``no_contact``, ``too_many_phases``,
            ``unknown_robot``, ``bad_friction``, ``bad_field``; and, from
            the admission of a running suite (:mod:`..admission`),
            ``message_too_large``, ``string_too_long``, ``too_many_contacts``,
            ``duplicate_effector``, ``short_duration``, ``bad_normal``,
            ``too_many_switches``, ``ocp_prepare_failed``, ``stance_mismatch``,
            ``wrong_robot``, ``bad_frame``, ``duplicate_plan_id``).
        phase: Index of the offending phase, or None for plan-wide errors.
        field: Dotted path of the offending field, e.g. ``contacts[1].placement``.
    """

    def __init__(self, reason: str, message: str, phase: int | None = None,
                 field: str | None = None) -> None:
        where = []
        if phase is not None:
            where.append(f"phase {phase}")
        if field:
            where.append(field)
        prefix = f"[{reason}] " + (f"{', '.join(where)}: " if where else "")
        super().__init__(prefix + message)
        self.reason = reason
        self.phase = phase
        self.field = field
        self.detail = message


class ConfigError(LpgError):
    """A configuration file is missing a field or holds an invalid value.

    Attributes:
        path: File the value came from.
        key: Offending key.
        reason: What is wrong with it.
    """

    def __init__(self, path: str, key: str, message: str) -> None:
        super().__init__(f"{path}: {key}: {message}")
        self.path = path
        self.key = key
        self.reason = message


class SolverError(LpgError):
    """The OCP solver failed to produce a usable solution.

    Attributes:
        status: Solver return status string.
        iterations: Iterations done before failing.
    """

    def __init__(self, status: str, iterations: int, message: str = "") -> None:
        super().__init__(f"solver failed ({status}, {iterations} iterations)"
                         + (f": {message}" if message else ""))
        self.status = status
        self.iterations = iterations
