"""Receding-horizon centroidal planning (paper Sec. V-C, run online).

Every tick solves the fixed-structure OCP over [t, t + H], warm-started from
the previous solution shifted onto the new grid. The problem is built once
(per robot, formulation and horizon); placements, activities, durations and
the initial state are parameters. The phase durations stay those of the
sequence (``OcpSettings.duration_bounds`` is for offline solves): a plan that
retimed the phase being executed would move contact switches the rest of the
pipeline already follows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
import numpy as np

from .contacts import PHASE_TIME_TOLERANCE, ContactSequence
from .dynamics import STATE_SIZE
from .exceptions import ConfigError, PlanError
from .ocp import CentroidalOcp, OcpSettings, OcpSolution, build_grid, initial_state
from .robot import RobotModel
from .trajectory import CentroidalState, CentroidalTrajectory


@dataclass(frozen=True)
class MpcResult:
    """Outcome of one receding-horizon tick.

    Attributes:
        time_s: Tick time, from the start of the sequence [s].
        trajectory: The plan over the horizon (absolute sequence times), or
            None when no valid plan exists yet.
        ok: The solve converged to a finite solution.
        fallback: ``trajectory`` is the previous valid plan, shifted.
        message: What happened, for people.
        solve_time_s: Wall time of the solve [s].
        iterations: Solver iterations.
        max_gap: Largest shooting gap of the solution.
        cost: Total cost.
        plan_id: Plan this tick worked on.
    """

    time_s: float
    trajectory: CentroidalTrajectory | None
    ok: bool
    fallback: bool
    message: str
    solve_time_s: float
    iterations: int
    max_gap: float
    cost: float
    plan_id: int


def state_vector(state: CentroidalState, mass: float) -> np.ndarray:
    """OCP state (c, dc, L/m) of a centroidal state, shape (9,)."""
    return np.concatenate([state.com, state.com_velocity, np.asarray(state.angular_momentum) / mass])


def tail(trajectory: CentroidalTrajectory, time_s: float) -> CentroidalTrajectory:
    """The part of a trajectory from ``time_s`` on (its state at ``time_s``
    first), holding the last knot when ``time_s`` is past the end."""
    first = trajectory.state_at(time_s)
    keep = trajectory.times > time_s + PHASE_TIME_TOLERANCE  # a knot at time_s is the first state itself
    times = np.concatenate([[first.time], trajectory.times[keep]])
    if len(times) < 2:
        times = np.array([first.time, first.time + 1e-3])
        keep_index = np.array([len(trajectory.times) - 1])
    else:
        keep_index = np.nonzero(keep)[0]

    def stack(head: np.ndarray, values: np.ndarray) -> np.ndarray:
        return np.concatenate([np.asarray(head)[None], values[keep_index]])

    forces = {name: stack(first.contact_forces[name], f) for name, f in trajectory.contact_forces.items()}
    phases = None
    if trajectory.knot_phases is not None:
        phases = stack(trajectory.phase_index_at(first.time), trajectory.knot_phases)
    return CentroidalTrajectory(times, stack(first.com, trajectory.com),
                                stack(first.com_velocity, trajectory.com_velocity),
                                stack(first.com_acceleration, trajectory.com_acceleration),
                                stack(first.angular_momentum, trajectory.angular_momentum),
                                stack(first.angular_momentum_rate, trajectory.angular_momentum_rate),
                                forces, trajectory.mass, trajectory.plan_id, phases)


def horizon_intervals(settings: OcpSettings, horizon_s: float) -> int:
    """Shooting intervals of a receding horizon of ``horizon_s`` [s]."""
    return max(4, int(round(settings.intervals_per_second * horizon_s)))


class RecedingHorizon:
    """The LPG in receding horizon.

    Args:
        robot: Robot model.
        settings: OCP settings (formulation, weights, solver).
        horizon_s: Horizon length H [s].
        intervals: Shooting intervals over the horizon (default:
            ``settings.intervals_per_second * H``).

    Raises:
        ConfigError: ``settings.duration_bounds`` is set (durations are
            optimised offline only).
    """

    def __init__(self, robot: RobotModel, settings: OcpSettings, horizon_s: float = 2.0,
                 intervals: int | None = None) -> None:
        if not (math.isfinite(horizon_s) and horizon_s > 0):
            raise ValueError(f"horizon must be > 0 s, got {horizon_s}")
        if settings.duration_bounds is not None:
            raise ConfigError("OcpSettings", "duration_bounds", "receding horizon keeps the sequence's durations")
        self.robot = robot
        self.settings = settings
        self.horizon_s = float(horizon_s)
        count = intervals or horizon_intervals(settings, horizon_s)
        self.ocp = CentroidalOcp(robot, settings, count)
        # every tick after the first warm-starts: build that solver (and the
        # compiled force distribution) now, not in the first ticks
        self.ocp.warm_solver  # noqa: B018
        self.ocp.distribution_newton  # noqa: B018
        self.sequence: ContactSequence | None = None
        self._solution: OcpSolution | None = None
        self._plan: CentroidalTrajectory | None = None

    @property
    def plan(self) -> CentroidalTrajectory | None:
        """Latest valid plan (absolute sequence times)."""
        return self._plan

    def set_sequence(self, sequence: ContactSequence, x0: np.ndarray | None = None) -> None:
        """Start planning a new sequence (the warm start is dropped).

        Args:
            sequence: Validated sequence; its time 0 is the moment it starts.
            x0: State at its start (c, dc, L/m); default at rest above its
                first contacts.
        """
        self.ocp.prepare(sequence)  # first: a plan that cannot be prepared leaves the running one in place
        self.sequence = sequence
        self._x0 = initial_state(sequence, self.robot) if x0 is None else np.asarray(x0, dtype=float)
        self._solution = None
        self._plan = None

    def step(self, time_s: float, measured_state: CentroidalState | None = None) -> MpcResult:
        """Re-plan from ``time_s`` [s] (sequence time).

        The initial state is ``measured_state`` when given (closed loop),
        else the previous plan at ``time_s`` (open loop).
        """
        if self.sequence is None:
            raise PlanError("bad_field", "no contact sequence set")
        plan_id = self.sequence.plan_id
        if measured_state is not None:
            x0 = state_vector(measured_state, self.robot.mass)
        elif self._plan is not None:
            x0 = state_vector(self._plan.state_at(time_s), self.robot.mass)
        else:
            x0 = self._x0
        if not np.all(np.isfinite(x0)) or x0.shape != (STATE_SIZE,):
            return self._failure(time_s, f"initial state is not finite: {np.asarray(x0).tolist()}", 0.0, 0)
        try:
            grid = build_grid(self.sequence, time_s, self.horizon_s, self.ocp.intervals)
            solution = self.ocp.solve(self.sequence, x0=x0, grid=grid, warm_start=self._solution)
            if not solution.converged and self._solution is not None:
                # a shifted iterate can be a poor interior-point start: retry cold
                retry = self.ocp.solve(self.sequence, x0=x0, grid=grid)
                retry.solve_time_s += solution.solve_time_s
                retry.iterations += solution.iterations
                solution = retry
        except (ValueError, PlanError) as error:
            return self._failure(time_s, str(error), 0.0, 0)
        if not solution.converged or not solution.trajectory.is_finite():
            return self._failure(time_s, f"solver did not converge ({solution.status}, "
                                 f"{solution.iterations} iterations)", solution.solve_time_s, solution.iterations)
        self._solution = solution
        self._plan = solution.trajectory
        return MpcResult(time_s, solution.trajectory, True, False, "ok", solution.solve_time_s,
                         solution.iterations, solution.max_gap, solution.cost, plan_id)

    def _failure(self, time_s: float, message: str, solve_time_s: float, iterations: int) -> MpcResult:
        plan_id = self.sequence.plan_id if self.sequence else 0
        if self._plan is None:
            return MpcResult(time_s, None, False, False, message + "; no valid plan to fall back on",
                             solve_time_s, iterations, math.nan, math.nan, plan_id)
        # The warm start is dropped: a failed iterate is a bad starting point.
        self._solution = None
        return MpcResult(time_s, tail(self._plan, time_s), False, True,
                         message + "; keeping the previous plan, shifted", solve_time_s, iterations,
                         math.nan, math.nan, plan_id)

