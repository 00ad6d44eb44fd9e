"""Centroidal plans for the simulation: the OCP over the whole sequence
offline, and the LPG's receding horizon re-planning from the measured state
(paper Sec. V-C), called in-process from the simulation loop."""

from __future__ import annotations

from centroidal_lpg.contacts import ContactSequence
from centroidal_lpg.exceptions import SolverError
from centroidal_lpg.mpc import RecedingHorizon
from centroidal_lpg.ocp import CentroidalOcp, OcpSettings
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


class MpcReplanner:
    """The LPG's receding horizon (:class:`centroidal_lpg.mpc.RecedingHorizon`)
    re-planning from the measured state: each call is one LPG tick. A failed
    tick keeps the current plan (the MPC's own fallback is the same plan,
    shifted).

    Args:
        mpc: The receding horizon (its OCP is built once; share it between
            runs: this resets its sequence and warm start).
        sequence: Contact sequence being executed.

    Attributes:
        failures: Ticks whose solve did not converge.
        solve_times: Wall time of every tick's solve [s].
    """

    def __init__(self, mpc: RecedingHorizon, sequence: ContactSequence) -> None:
        self.mpc = mpc
        self.sequence = sequence
        mpc.set_sequence(sequence)
        self.failures = 0
        self.solve_times: list[float] = []

    def replan(self, time: float, measured: CentroidalState) -> CentroidalTrajectory | None:
        """Plan from the measured state at sequence time ``time`` [s]; None
        when the tick fails or the sequence is over (the caller keeps its
        current plan, which ends at rest)."""
        if time >= self.sequence.duration:
            return None
        result = self.mpc.step(time, measured_state=measured)
        self.solve_times.append(result.solve_time_s)
        if not result.ok:
            self.failures += 1
            return None
        return result.trajectory


class ReplannerFactory:
    """One receding horizon for many runs, a fresh :class:`MpcReplanner` per run.

    Args:
        robot: The robot.
        sequence: Contact sequence of the runs.
        horizon: Window length [s].
        settings: OCP settings (default: ``config/ocp.yaml``).
    """

    def __init__(self, robot: RobotModel, sequence: ContactSequence, horizon: float = 2.0,
                 settings: OcpSettings | None = None) -> None:
        self.sequence = sequence
        self.mpc = RecedingHorizon(robot, settings or OcpSettings.from_yaml(), horizon_s=horizon)
        self.replanners: list[MpcReplanner] = []

    def __call__(self) -> MpcReplanner:
        replanner = MpcReplanner(self.mpc, self.sequence)
        self.replanners.append(replanner)
        return replanner

    @property
    def solve_times(self) -> list[float]:
        """Wall time of every tick of every run [s]."""
        return [t for r in self.replanners for t in r.solve_times]

    @property
    def failures(self) -> int:
        """Failed ticks over every run."""
        return sum(r.failures for r in self.replanners)
