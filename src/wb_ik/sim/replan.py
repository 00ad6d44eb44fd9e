"""Centroidal plans from the OCP for the simulation: the whole sequence
offline, and re-planning from the measured state in receding horizon (paper
Sec. V-C), what the LPG does in closed loop, here called in-process from the
simulation loop."""

from __future__ import annotations

import numpy as np

from centroidal_lpg.contacts import ContactSequence
from centroidal_lpg.exceptions import SolverError
from centroidal_lpg.ocp import CentroidalOcp, OcpSettings, OcpSolution
from centroidal_lpg.robot import RobotModel
from centroidal_lpg.trajectory import CentroidalState, CentroidalTrajectory


def offline_plan(robot: RobotModel, sequence: ContactSequence,
                 settings: OcpSettings | None = None) -> CentroidalTrajectory:
    """The OCP solved over the whole sequence (+ 0.2 s at rest), from rest.

    Raises:
        SolverError: The solve did not converge.
    """
    settings = settings or OcpSettings.from_yaml()
    intervals = max(4, int(round((sequence.duration + 0.2) * settings.intervals_per_second)))
    solution = CentroidalOcp(robot, settings, intervals).solve(sequence)
    if not solution.converged:
        raise SolverError(solution.status, solution.iterations,
                          f"{settings.solver}: centroidal OCP of plan {sequence.plan_id} did not converge")
    return solution.trajectory


class OcpReplanner:
    """Solves the centroidal OCP over [t, t + horizon] from the measured
    state (c, dc/dt, L / m), warm-started from the previous solve.

    Args:
        robot: The robot.
        sequence: Contact sequence being executed.
        ocp: A built OCP (its build is the slow part: share it between runs).
        horizon: Window length [s].

    Attributes:
        failures: Solves that did not converge (their plan is not used).
        solve_times: Wall time of every solve [s].
    """

    def __init__(self, robot: RobotModel, sequence: ContactSequence, ocp: CentroidalOcp,
                 horizon: float = 2.0) -> None:
        self.robot = robot
        self.sequence = sequence
        self.ocp = ocp
        self.horizon = horizon
        self.previous: OcpSolution | None = None
        self.failures = 0
        self.solve_times: list[float] = []

    @classmethod
    def build_ocp(cls, robot: RobotModel, horizon: float = 2.0, settings: OcpSettings | None = None) -> CentroidalOcp:
        """The OCP sized for ``horizon`` [s] at the settings' interval density."""
        settings = settings or OcpSettings.from_yaml()
        intervals = max(4, int(round(horizon * settings.intervals_per_second)))
        return CentroidalOcp(robot, settings, intervals)

    def replan(self, time: float, measured: CentroidalState) -> CentroidalTrajectory | None:
        """Plan from the measured state at sequence time ``time`` [s]; None
        when the solve fails or the sequence is over (the caller keeps its
        current plan, which ends at rest)."""
        if time >= self.sequence.duration:
            return None
        x0 = np.concatenate([measured.com, measured.com_velocity, measured.angular_momentum / self.robot.mass])
        solution = self.ocp.solve(self.sequence, x0=x0, t0=time, horizon=self.horizon, warm_start=self.previous)
        self.solve_times.append(solution.solve_time_s)
        if not solution.converged:
            self.failures += 1
            return None
        self.previous = solution
        return solution.trajectory


class ReplannerFactory:
    """Builds the OCP once and a fresh :class:`OcpReplanner` per run.

    Args:
        robot: The robot.
        sequence: Contact sequence of the runs.
        horizon: Window length [s].
    """

    def __init__(self, robot: RobotModel, sequence: ContactSequence, horizon: float = 2.0) -> None:
        self.robot = robot
        self.sequence = sequence
        self.horizon = horizon
        self.ocp = OcpReplanner.build_ocp(robot, horizon)
        self.replanners: list[OcpReplanner] = []

    def __call__(self) -> OcpReplanner:
        replanner = OcpReplanner(self.robot, self.sequence, self.ocp, self.horizon)
        self.replanners.append(replanner)
        return replanner

    @property
    def solve_times(self) -> list[float]:
        """Wall time of every solve of every run [s]."""
        return [t for r in self.replanners for t in r.solve_times]

    @property
    def failures(self) -> int:
        """Failed solves over every run."""
        return sum(r.failures for r in self.replanners)
