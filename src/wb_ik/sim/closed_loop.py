"""Execution of a plan in simulation: the tracking controller at the physics
rate, the planner re-planning from the measured state at its own tick.

Open loop tracks the original references; closed loop feeds the measured
state back, into the controller's centroidal task every physics step and,
when a re-planner is given, into a new centroidal plan every LPG tick.
"""

from __future__ import annotations

import time as wall_clock
from dataclasses import dataclass, field
from typing import Callable, Protocol

import numpy as np
import yaml

from centroidal_lpg.contacts import ContactSequence
from centroidal_lpg.exceptions import PlanError
from centroidal_lpg.robot import RobotModel
from centroidal_lpg.scenario import scenario_from_dict, scenario_path
from centroidal_lpg.trajectory import CentroidalState, CentroidalTrajectory

from .controller import ControllerSettings, TrackingController
from .reference import JointTrajectory, PlanReference, initial_configuration
from .simulator import MeasuredState, Push, Simulator

FALL_HEIGHT_RATIO = 0.6
"""A CoM below this fraction of its initial height counts as a fall [-]."""

FALL_TILT = 0.8
"""A base tilted by more than this from the vertical counts as a fall [rad]."""


class Replanner(Protocol):
    """Something that re-plans the centroidal trajectory from a measured state
    (the LPG in receding horizon)."""

    def replan(self, time: float, measured: CentroidalState) -> CentroidalTrajectory | None:
        """New plan from the measured state at sequence time ``time`` [s], or
        None to keep the current one (failed solve, or nothing left to plan)."""


@dataclass
class RunLog:
    """What one simulated run recorded, one row per physics step.

    Attributes:
        times: [s], (N,).
        com: Measured CoM [m], (N, 3).
        com_velocity: Measured CoM velocity [m/s], (N, 3).
        com_planned: CoM of the reference being tracked [m], (N, 3).
        com_original: CoM of the original plan [m], (N, 3).
        q: Measured configurations, (N, nq).
        v: Measured velocities, (N, nv).
        effector_positions: Per effector, frame position [m], (N, 3).
        contact_points: Per effector, contact points in its frame [m], (P, 3).
        in_contact: Per effector, measured contact, (N,).
        planned_contact: Per effector, contact in the plan, (N,).
        torque_saturated: A torque hit its limit, (N,).
        fell: The run stopped on a fall.
        fall_time: When [s] (nan if no fall).
        replans: Number of new plans taken from the re-planner.
        wall_time_s: Wall time of the run [s].
        cpu_time_s: CPU time of this process during the run [s].
        controller_time_s: Wall time spent in the controller [s].
        planner_time_s: Wall time spent re-planning [s].
    """

    times: list[float] = field(default_factory=list)
    com: list[np.ndarray] = field(default_factory=list)
    com_velocity: list[np.ndarray] = field(default_factory=list)
    com_planned: list[np.ndarray] = field(default_factory=list)
    com_original: list[np.ndarray] = field(default_factory=list)
    q: list[np.ndarray] = field(default_factory=list)
    v: list[np.ndarray] = field(default_factory=list)
    effector_positions: dict[str, list[np.ndarray]] = field(default_factory=dict)
    contact_points: dict[str, np.ndarray] = field(default_factory=dict)
    in_contact: dict[str, list[bool]] = field(default_factory=dict)
    planned_contact: dict[str, list[bool]] = field(default_factory=dict)
    torque_saturated: list[bool] = field(default_factory=list)
    fell: bool = False
    fall_time: float = float("nan")
    replans: int = 0
    wall_time_s: float = 0.0
    cpu_time_s: float = 0.0
    controller_time_s: float = 0.0
    planner_time_s: float = 0.0

    def joint_trajectory(self) -> JointTrajectory:
        """The executed whole-body motion as a joint trajectory (accelerations
        by finite differences of the velocities)."""
        times = np.array(self.times)
        v = np.array(self.v)
        a = np.gradient(v, times, axis=0)
        return JointTrajectory(times, np.array(self.q), v, a)


@dataclass(frozen=True)
class RunMetrics:
    """Summary of a run.

    Attributes:
        completed: Reached the end without falling.
        max_com_error: Largest |c_measured - c_original_plan| [m].
        final_com_error: The same at the end [m].
        final_com_speed: |dc/dt| at the end [m/s].
        final_support_margin: Distance of the final CoM's ground projection
            inside the convex hull of the last phase's contact points [m]
            (negative: outside).
        max_foot_slip: Largest horizontal drift of a foot while it is in
            contact, measured from where that contact started [m].
        max_placement_error: Largest horizontal distance between a touch-down
            and the planned placement [m].
        realtime_factor: Simulated time / wall time [-].
        realtime_factor_cpu: Simulated time / CPU time [-] (what the wall
            ratio would be on an unshared core).
        physics_rate: Physics steps per simulated second [Hz].
    """

    completed: bool
    max_com_error: float
    final_com_error: float
    final_com_speed: float
    final_support_margin: float
    max_foot_slip: float
    max_placement_error: float
    realtime_factor: float
    realtime_factor_cpu: float
    physics_rate: float


def run(simulator: Simulator, controller: TrackingController, reference: PlanReference, duration: float,
        pushes: tuple[Push, ...] = (), replanner: Replanner | None = None, replan_period: float = 0.1) -> RunLog:
    """Simulate ``duration`` [s] of the plan from the simulator's current state.

    Args:
        simulator: A reset simulator (time 0 = sequence start).
        controller: The tracking controller.
        reference: References along the plan; its centroidal trajectory is
            replaced by each re-plan.
        duration: Simulated time [s].
        pushes: External pushes to apply.
        replanner: Re-plans from the measured state every ``replan_period``
            (None: keep the original plan).
        replan_period: LPG tick [s].
    """
    log = RunLog()
    for push in pushes:
        simulator.push(push)
    original = reference.trajectory
    effectors = tuple(simulator.mj.sole_geoms)
    for name in effectors:
        log.contact_points[name] = simulator.robot.config.effectors[name].points_in_contact_frame
        log.effector_positions[name] = []
        log.in_contact[name] = []
        log.planned_contact[name] = []
    initial_height = simulator.measure().centroidal.com[2]
    steps = int(round(duration / simulator.timestep))
    steps_per_tick = max(1, int(round(replan_period / simulator.timestep)))
    start, start_cpu = wall_clock.perf_counter(), wall_clock.process_time()
    for k in range(steps):
        measured = simulator.measure()
        if replanner is not None and k > 0 and k % steps_per_tick == 0:
            tick = wall_clock.perf_counter()
            plan = replanner.replan(measured.time, measured.centroidal)
            log.planner_time_s += wall_clock.perf_counter() - tick
            if plan is not None:
                log.replans += 1
                reference.replace_trajectory(plan)
        target = reference.at(measured.time)
        tick = wall_clock.perf_counter()
        output = controller.compute(measured.q, measured.v, target)
        log.controller_time_s += wall_clock.perf_counter() - tick
        positions = simulator.effector_positions()
        log.times.append(measured.time)
        log.com.append(measured.centroidal.com)
        log.com_velocity.append(measured.centroidal.com_velocity)
        log.com_planned.append(target.centroidal.com)
        log.com_original.append(original.state_at(measured.time).com)
        log.q.append(measured.q)
        log.v.append(measured.v)
        log.torque_saturated.append(output.saturated)
        for name in effectors:
            log.effector_positions[name].append(positions[name])
            log.in_contact[name].append(name in measured.contact_wrenches)
            log.planned_contact[name].append(name in target.contacts)
        if fallen(measured, initial_height):
            log.fell = True
            log.fall_time = measured.time
            break
        simulator.step(output.torque)
    log.wall_time_s = wall_clock.perf_counter() - start
    log.cpu_time_s = wall_clock.process_time() - start_cpu
    return log


def fallen(measured: MeasuredState, initial_height: float) -> bool:
    """A fall: the CoM below ``FALL_HEIGHT_RATIO`` of ``initial_height`` [m],
    or the base tilted more than ``FALL_TILT`` from the vertical."""
    quat = measured.q[3:7]
    # z axis of the base in the world: third column of R(quat).
    x, y, z, w = quat
    up = 1.0 - 2.0 * (x * x + y * y)
    tilt = float(np.arccos(np.clip(up, -1.0, 1.0)))
    return measured.centroidal.com[2] < FALL_HEIGHT_RATIO * initial_height or tilt > FALL_TILT


def metrics(log: RunLog, sequence: ContactSequence, duration: float, timestep: float) -> RunMetrics:
    """Summary of a run (see :class:`RunMetrics`) against its contact sequence."""
    com = np.array(log.com)
    error = np.linalg.norm(com - np.array(log.com_original), axis=1)
    slip, placement = 0.0, 0.0
    for name, positions in log.effector_positions.items():
        p = np.array(positions)
        planned = np.array(log.planned_contact[name])
        # Contact intervals of the plan; slip is measured from the position
        # 0.05 s after the planned touch-down (the foot settles).
        edges = np.flatnonzero(np.diff(np.r_[0, planned.astype(int), 0]))
        settle = int(round(0.05 / timestep))
        for begin, end in zip(edges[::2], edges[1::2]):
            anchor = min(begin + settle, end - 1)
            drift = np.linalg.norm(p[anchor:end, :2] - p[anchor, :2], axis=1)
            slip = max(slip, float(drift.max(initial=0.0)))
            patch = sequence.phase_at(log.times[anchor]).contact(name)
            if patch is not None:
                placement = max(placement, float(np.linalg.norm(p[anchor, :2] - patch.position_world[:2])))
    sim_time = log.times[-1] - log.times[0] + timestep if log.times else 0.0
    completed = not log.fell and sim_time >= duration - 2 * timestep
    margin = support_margin(com[-1, :2], sequence, robot_points=log.contact_points)
    return RunMetrics(completed, float(error.max()), float(error[-1]), float(np.linalg.norm(log.com_velocity[-1])),
                      margin, slip, placement,
                      sim_time / log.wall_time_s if log.wall_time_s > 0 else float("nan"),
                      sim_time / log.cpu_time_s if log.cpu_time_s > 0 else float("nan"), 1.0 / timestep)


def support_margin(point_xy: np.ndarray, sequence: ContactSequence,
                   robot_points: dict[str, np.ndarray]) -> float:
    """Signed distance [m] of a ground point inside the convex hull of the
    last phase's contact points (positive inside)."""
    from scipy.spatial import ConvexHull

    last = sequence.phases[-1]
    corners = np.concatenate([robot_points[c.effector] @ c.rotation_world.T + c.position_world
                              for c in last.contacts if c.effector in robot_points])[:, :2]
    hull = ConvexHull(corners)
    # Facet equations: normal . x + offset <= 0 inside, normals of unit length.
    return float(-np.max(hull.equations[:, :2] @ point_xy + hull.equations[:, 2]))


def survived(result: RunMetrics, placement_tolerance: float = 0.05, rest_speed: float = 0.05) -> bool:
    """The robot kept walking and reached the goal: no fall, every
    touch-down within ``placement_tolerance`` [m] of its placement, and at
    the end the CoM is over the final support, nearly at rest
    (``rest_speed`` [m/s])."""
    return (result.completed and result.max_placement_error < placement_tolerance
            and result.final_support_margin > 0.0 and result.final_com_speed < rest_speed)


def retimed_scenario(name: str, support_duration: float, steps: int | None = None) -> ContactSequence:
    """A scenario's footsteps with every double support (the first included)
    lasting ``support_duration`` [s], optionally only its first ``steps``
    steps; the quasi-static stand-in plan needs slow weight transfers."""
    data = yaml.safe_load(scenario_path(name).read_text())
    if "steps" not in data:
        raise PlanError("bad_field", f"scenario '{name}' has explicit phases, not footsteps: cannot retime it")
    data.update(initial_duration=max(support_duration, float(data.get("initial_duration", 0.0))),
                support_duration=support_duration,
                final_duration=max(support_duration, float(data.get("final_duration", 0.0))))
    if steps is not None:
        data["steps"] = data["steps"][:steps]
    return scenario_from_dict(data, name).sequence


class Experiment:
    """One plan run in simulation many times: closed loop (the task-space
    controller on the measured centroidal state, re-planned every tick when
    a re-planner is given) or open loop (joint-space replay of the unpushed
    closed-loop run's whole-body motion, no centroidal feedback).

    Args:
        robot: The robot.
        sequence: Contact sequence.
        trajectory: Centroidal plan.
        simulator: Simulator to reuse (default: a new one at 500 Hz).
        replanner_factory: Builds a fresh :class:`Replanner` for each
            closed-loop run (None: track the original plan).
        replan_period: LPG tick [s].
        settle_time: Simulated time after the end of the sequence, holding
            its last reference, before the run is judged [s].
    """

    def __init__(self, robot: RobotModel, sequence: ContactSequence, trajectory: CentroidalTrajectory,
                 simulator: Simulator | None = None,
                 replanner_factory: Callable[[], Replanner] | None = None, replan_period: float = 0.1,
                 settle_time: float = 0.5) -> None:
        self.robot = robot
        self.sequence = sequence
        self.trajectory = trajectory
        self.simulator = simulator or Simulator(robot)
        self.q0 = initial_configuration(robot, sequence)
        self.replanner_factory = replanner_factory
        self.replan_period = replan_period
        self.duration = sequence.duration + settle_time
        mj = self.simulator.mj
        armature = self.simulator.settings.armature
        self.closed_controller = TrackingController(robot, mj.effort_limit, mj.joint_damping, armature,
                                                    ControllerSettings.task_space())
        self.open_controller = TrackingController(robot, mj.effort_limit, mj.joint_damping, armature,
                                                  ControllerSettings.joint_space())
        self._nominal: RunLog | None = None

    def evaluate(self, log: RunLog) -> RunMetrics:
        """Metrics of a run of this experiment."""
        return metrics(log, self.sequence, self.duration, self.simulator.timestep)

    def closed_loop(self, pushes: tuple[Push, ...] = ()) -> tuple[RunLog, RunMetrics]:
        """Run the plan in closed loop."""
        self.simulator.reset(self.q0)
        replanner = self.replanner_factory() if self.replanner_factory is not None else None
        log = run(self.simulator, self.closed_controller,
                  PlanReference(self.robot, self.sequence, self.trajectory, posture=self.q0),
                  self.duration, pushes, replanner, self.replan_period)
        return log, self.evaluate(log)

    @property
    def nominal(self) -> RunLog:
        """The unpushed closed-loop run (computed once)."""
        if self._nominal is None:
            self._nominal = self.closed_loop()[0]
        return self._nominal

    def open_loop(self, pushes: tuple[Push, ...] = ()) -> tuple[RunLog, RunMetrics]:
        """Replay the nominal run's whole-body motion and forces in open loop."""
        joints = self.nominal.joint_trajectory()
        self.simulator.reset(self.q0)
        log = run(self.simulator, self.open_controller,
                  PlanReference(self.robot, self.sequence, self.trajectory, joints=joints),
                  self.duration, pushes)
        return log, self.evaluate(log)
