"""lpg node: the centroidal OCP in receding horizon (paper Sec. V-C).

Each tick at time t: activate the newest received contact sequence if its
start stamp is <= t (the switch happens at the first tick at or after the
stamp, from the current reference state at t, or from the newest measured
state in closed loop), solve over the horizon from the plan time
``t - stamp``, publish the horizon (``centroidal_trajectory``), the state at
t (``centroidal_reference``) and ``lpg/status``. A failed solve publishes the
previous solution shifted to t with ``fallback = true`` and an ERROR
status; nothing non-finite is ever published. After its last tick
(plan time >= duration) a plan is done and the node idles.

A restarted node (or one started late) gets the running plan from
``contact_sequence`` (transient local) and picks it up from the robot's
current state: the newest measured state in closed loop, the IK's
whole-body state (``ik/latest_state``, latched) in open loop. When that
state belongs to the plan and carries an earlier ``plan_time`` (the robot
stopped during the outage) the plan resumes at that plan time, its start
moved later by the outage (every output's ``plan_time`` says so; the IK and
contact_sequence follow it); otherwise at the clock's plan time. It
waits, with a WARN status once a second, until one arrives. In open loop
it starts from rest where the plan starts only when no IK has moved the
robot: the subscription matched the IK's latched publisher ``MATCH_GRACE_S``
ago and got nothing (an IK that has a state sends it on matching), or no IK
is on the graph for ``STATE_WAIT_S``; an IK that is on the graph but not yet
matched (slow discovery on a loaded machine) is waited for. A plan that
ended (at the robot's plan time) before the node started is not replayed.

A plan whose OCP preparation fails gets an ERROR status
(``ocp_prepare_failed``) and is dropped; the running plan stays active. On
a timer, a tick later than 3 periods (a stall) and a delivered rate below
90 % of ``rate`` over a second are reported as WARN (``stalled``,
``rate_missed``); in closed loop, so is, once per outage, a tick whose
newest measured state is older than 3 periods (``stale_measurement``). The
node takes only the newest measured state (a subscription of depth 1).

Plans arriving faster than the ticks never queue: the subscription keeps
only the newest, each tick activates at most one plan and runs one solve,
and ``lpg/status.active_plan_id`` names the plan solved.

Time is injectable: with ``use_timer = false`` the owner calls
:meth:`LpgNode.tick` with the (sim) time; otherwise a timer at ``rate``
calls it with the node's clock.
"""

from __future__ import annotations

import dataclasses
import sys
import threading
import traceback

import numpy as np
from lpg_msgs.msg import CentroidalState as CentroidalStateMsg
from lpg_msgs.msg import CentroidalTrajectory as CentroidalTrajectoryMsg
from lpg_msgs.msg import ContactSequence as ContactSequenceMsg
from lpg_msgs.msg import SolverStatus
from rcl_interfaces.msg import SetParametersResult
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ..contacts import ContactSequence
from ..exceptions import ConfigError, LpgError
from ..mpc import RecedingHorizon, state_vector, tail
from ..ocp import OcpSettings
from ..ocp.settings import CONTROLS
from ..rate import RateMonitor
from ..robot import RobotModel, load_robot
from ..trajectory import CentroidalTrajectory
from .common import (CountingNode, QOS_LATCHED, QOS_STREAM, TOPIC_IK_LATEST, TOPIC_MEASURED, TOPIC_REFERENCE,
                     TOPIC_SEQUENCE, TOPIC_STATUS, TOPIC_TRAJECTORY, now_s, status_msg)
from .conversions import (knot_contact_points, sequence_from_msg, state_from_msg, state_is_finite,
                          state_to_msg, trajectory_to_msg)
from .parameters import declare, lpg_specs, ocp_settings_with, refusal

SOURCE = "lpg"
STATE_WAIT_S = 2.0
"""Open loop, how long a node that meets a running plan and sees no IK on
the graph waits before it takes the robot to be where the plan started, at
rest [s]."""
MATCH_GRACE_S = 1.0
"""Open loop, how long after matching the IK's latched state publisher
without receiving a state the node takes the IK to have none [s]."""
STALE_MEASUREMENT_S = 0.1
"""Closed loop, the smallest age of the newest measured state at a tick that
is reported (WARN ``stale_measurement``; the bound is 3 periods above it) [s]."""
QOS_NEWEST = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
"""centroidal_state_measured as the lpg takes it: the newest only. The
executor takes one message per subscription and wait, so a deep queue that
once filled (the lpg starved) stayed behind (re-planning from states 0.7 s
old: the simulated robot fell)."""


def held(trajectory: CentroidalTrajectory, time_s: float, period_s: float) -> CentroidalTrajectory:
    """The last knot of a trajectory that ended before ``time_s``, held over
    [time_s, time_s + period_s] (a fallback past the end of the previous
    plan: the published reference keeps the tick's time and stays
    consistent, c'' and the forces coming from the same knot)."""
    last = -1
    return CentroidalTrajectory(
        np.array([time_s, time_s + period_s]), np.repeat(trajectory.com[last:], 2, axis=0),
        np.repeat(trajectory.com_velocity[last:], 2, axis=0), np.repeat(trajectory.com_acceleration[last:], 2, axis=0),
        np.repeat(trajectory.angular_momentum[last:], 2, axis=0),
        np.repeat(trajectory.angular_momentum_rate[last:], 2, axis=0),
        {name: np.repeat(f[last:], 2, axis=0) for name, f in trajectory.contact_forces.items()},
        trajectory.mass, trajectory.plan_id,
        None if trajectory.knot_phases is None else np.repeat(trajectory.knot_phases[last:], 2))


@dataclasses.dataclass
class ActivePlan:
    """The plan being executed.

    Attributes:
        sequence: Its contact sequence.
        start_s: Absolute time of its start [s]: the ContactSequence stamp,
            later by an outage after which the plan resumed where the robot
            had stopped.
        last: Last good horizon solution, for the fallback.
        done: True after its last tick.
        hold_at: Plan time [s] it stays at until its first solution (a plan
            resumed where the robot stopped: failed first solves must not
            run the clock on while the robot stands), or None.
    """

    sequence: ContactSequence
    start_s: float
    last: CentroidalTrajectory | None = None
    done: bool = False
    hold_at: float | None = None


@dataclasses.dataclass(frozen=True)
class TickReport:
    """What one tick did (for the in-process runner and tests).

    Attributes:
        time_s: Tick time [s].
        plan_id: Active plan (0: none).
        published: True when a reference was published.
        ok: True when the solve succeeded.
        fallback: True when the shifted previous plan was published.
        solve_time_s: Solver wall time [s].
        done: True when this was the plan's last tick.
    """

    time_s: float
    plan_id: int
    published: bool
    ok: bool
    fallback: bool
    solve_time_s: float
    done: bool


class LpgNode(CountingNode):
    """Receding-horizon centroidal pattern generator.

    Parameters (ROS; ranges, descriptions and defaults in
    :func:`.parameters.lpg_specs`, docs/ros_pipeline.md):
        rate (float): Tick rate [Hz] in (0, 1000] (default 100). Applied at
            the next tick: the timer is re-created at the new period.
        horizon (float): Horizon length [s] in (0, 10] (default 2.0).
        control (str): ``forces`` or ``wrench`` (default: config/ocp.yaml's).
        ocp.weight_* (float): The OCP's cost weights (``OcpSettings``), finite
            and >= 0 (defaults: config/ocp.yaml's).
            ``horizon``, ``control`` and the weights are applied at the next
            plan activation: the running plan keeps the receding horizon it
            was activated with (``settings``, ``horizon``, ``control`` say
            which), and the activation builds the OCP of the new values
            (seconds: that tick is late) unless one is cached.
        robot (str): Robot used until a sequence names another.
        closed_loop (bool): Re-plan from ``centroidal_state_measured``.
        compiled (bool): Compiled NLP functions (``OcpSettings.compiled``:
            ~2x faster ticks; the first start on a machine spends seconds to a
            minute in gcc, later starts load the cached library). Without a C
            compiler the node logs a warning and runs interpreted.
        world_frame (str): Frame of the outputs [world].
        use_timer (bool): Tick from a timer on the node's clock (false: the
            owner calls :meth:`tick`).
        The last five are read-only. A value out of range is refused with
        the reason (``SetParametersResult.reason``), at a set and at start
        (an override or ``--params-file``: the constructor raises).
    """

    def __init__(self, **node_options) -> None:
        super().__init__("lpg", **node_options)
        shipped = OcpSettings.from_yaml()
        self._specs = lpg_specs(shipped)
        # registered before declaring: an override or --params-file value is checked too
        self.add_on_set_parameters_callback(self._check_parameters)
        values = declare(self, self._specs)
        self.rate = float(values["rate"])
        self.robot_name = str(values["robot"])
        self.closed_loop = bool(values["closed_loop"])
        self.world_frame = str(values["world_frame"])
        use_timer = bool(values["use_timer"])
        # what the next plan activation takes (the running plan keeps its own: ``settings``)
        self._requested = (ocp_settings_with(shipped, values), float(values["horizon"]))
        self._horizons: dict[tuple[str, OcpSettings, float], RecedingHorizon] = {}
        self.active: ActivePlan | None = None  # before the first _mpc: it looks for the running plan
        self.robot: RobotModel = load_robot(self.robot_name)
        # Build the OCP before the first tick, and before the publishers exist:
        # their appearance in the graph tells a runner that the node is ready.
        self._mpc(self.robot_name)
        self.trajectory_publisher = self.create_publisher(CentroidalTrajectoryMsg, TOPIC_TRAJECTORY, QOS_STREAM)
        self.reference_publisher = self.create_publisher(CentroidalStateMsg, TOPIC_REFERENCE, QOS_STREAM)
        self.status_publisher = self.create_publisher(SolverStatus, TOPIC_STATUS, QOS_STREAM)
        self.create_subscription(ContactSequenceMsg, TOPIC_SEQUENCE, self._on_sequence, QOS_LATCHED)
        if self.closed_loop:
            self.create_subscription(CentroidalStateMsg, TOPIC_MEASURED, self._on_measured, QOS_NEWEST)
        else:  # open loop the robot is where the IK's motion is: a restarted node resumes there
            self._latest_subscription = self.create_subscription(CentroidalStateMsg, TOPIC_IK_LATEST,
                                                                 self._on_robot_state, QOS_LATCHED)
        self._lock = threading.Lock()
        self._pending: tuple[ContactSequence, float] | None = None
        self._measured: CentroidalStateMsg | None = None
        self._robot_state: CentroidalStateMsg | None = None
        self._waiting_reported_s = -float("inf")
        self._waiting_since_s: float | None = None
        self._stale_reported = False  # a stale measurement was reported, and is not fresh again yet
        self._matched_since_s: float | None = None
        self._ticks = RateMonitor(self.rate)
        self.superseded = 0
        self.reports: list[TickReport] = []
        self.timer_driven = use_timer
        self._timer = self.create_timer(1.0 / self.rate, lambda: self.tick(now_s(self))) if use_timer else None
        # last: applying a change needs everything above (declaring calls it too)
        self.add_post_set_parameters_callback(self._apply_parameters)

    def _mpc(self, robot_name: str, next_plan: bool = False) -> RecedingHorizon:
        """The receding horizon of the running plan; with ``next_plan`` (a plan's
        activation) the one of the current parameters (``horizon``, ``control``,
        ``ocp.*``), built on first use and cached per (robot, settings, horizon):
        the first activation after a change spends the OCP build in its tick."""
        running = self._running()
        if not next_plan and running is not None and running.robot.config.name == robot_name:
            return running
        settings, horizon_s = self._requested
        key = (robot_name, settings, horizon_s)
        if key not in self._horizons:
            robot = load_robot(robot_name)
            try:
                horizon = RecedingHorizon(robot, settings, horizon_s=horizon_s)
            except ConfigError as error:
                if not settings.compiled:
                    raise
                self.get_logger().warning(f"{error}; running the OCP interpreted")
                settings = dataclasses.replace(settings, compiled=False)
                self._requested = (settings, horizon_s)
                key = (robot_name, settings, horizon_s)
                horizon = RecedingHorizon(robot, settings, horizon_s=horizon_s)
            self._horizons[key] = horizon
        if next_plan:
            # keep one horizon per robot for the parameters, and the running plan's
            # until the new plan has replaced it (its preparation may fail)
            self._horizons = {k: mpc for k, mpc in self._horizons.items()
                              if k[1:] == key[1:] or mpc is running}
        return self._horizons[key]

    def _running(self) -> RecedingHorizon | None:
        """The receding horizon holding the active plan's sequence."""
        active = self.active
        if active is None:
            return None
        return next((mpc for mpc in list(self._horizons.values()) if mpc.sequence is active.sequence), None)

    @property
    def settings(self) -> OcpSettings:
        """OCP settings of the running plan (before any plan: of the next)."""
        running = self._running()
        return running.settings if running is not None else self._requested[0]

    @property
    def horizon(self) -> float:
        """Horizon of the running plan (before any plan: of the next) [s]."""
        running = self._running()
        return running.horizon_s if running is not None else self._requested[1]

    @property
    def control(self) -> str:
        """Control of the running plan (``forces`` / ``wrench``)."""
        return self.settings.control

    def _check_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        """Refuse a value out of its parameter's range or choices, saying why."""
        reason = refusal(self._specs, {parameter.name: parameter.value for parameter in parameters})
        return SetParametersResult(successful=not reason, reason=reason)

    def _apply_parameters(self, parameters: list[Parameter]) -> None:
        """Take accepted values: ``rate`` from the next tick, the OCP's at the
        next plan activation (see the class docstring)."""
        values = {parameter.name: parameter.value for parameter in parameters}
        if "rate" in values:
            self.rate = float(values["rate"])
            self._ticks.rate_hz = self.rate  # the stall / missed-rate watch expects the new rate
            if self._timer is not None:
                self.destroy_timer(self._timer)
                self._timer = self.create_timer(1.0 / self.rate, lambda: self.tick(now_s(self)))
        settings, horizon_s = self._requested
        self._requested = (ocp_settings_with(settings, values), float(values.get("horizon", horizon_s)))

    def _on_sequence(self, msg: ContactSequenceMsg) -> None:
        sequence, start_s = sequence_from_msg(msg)
        with self._lock:
            if self._pending is not None:
                self.superseded += 1  # several plans between two ticks: the newest wins
            self._pending = (sequence, start_s)

    def _on_measured(self, msg: CentroidalStateMsg) -> None:
        if state_is_finite(msg):
            with self._lock:
                self._measured = msg

    def _on_robot_state(self, msg: CentroidalStateMsg) -> None:
        if state_is_finite(msg):
            with self._lock:
                self._robot_state = msg

    @property
    def done(self) -> bool:
        """True when the active plan is done and no other plan waits."""
        return self.active is not None and self.active.done and self._pending is None

    def _unmoved_robot(self, time_s: float) -> str | None:
        """Open loop, while waiting for the IK's state: why the robot has
        certainly not moved (no IK moved it), or None while that is unknown."""
        if self._latest_subscription.get_publisher_count() > 0:
            if self._matched_since_s is None:
                self._matched_since_s = time_s
            if time_s - self._matched_since_s >= MATCH_GRACE_S:
                return f"the IK sent no state on {TOPIC_IK_LATEST} when matched, it has not moved the robot"
            return None
        self._matched_since_s = None
        if self.count_publishers(TOPIC_IK_LATEST) == 0 and time_s - self._waiting_since_s >= STATE_WAIT_S:
            return f"no IK on the graph ({TOPIC_IK_LATEST}) for {STATE_WAIT_S:g} s, none has moved the robot"
        return None

    def _activate(self, time_s: float) -> str:
        """Switch to the newest pending plan if its start has come.

        Returns:
            Why a plan that is due stays pending ('' when none waits, or it
            was activated or dropped).
        """
        with self._lock:
            pending = self._pending
            if pending is None or pending[1] > time_s + 1e-9:
                return ""
            measured = self._measured if self.closed_loop else self._robot_state
        sequence, start_s = pending
        plan_time = time_s - start_s
        # A fresh node (first start or restart) meeting a plan that is already
        # running has no state of its own to continue from: the robot's is the one.
        joined_late = self.active is None and plan_time > 1.0 / self.rate + 1e-9
        topic = TOPIC_MEASURED if self.closed_loop else TOPIC_IK_LATEST
        state, how = None, "from rest"
        if joined_late and measured is None:
            if self._waiting_since_s is None:
                self._waiting_since_s = time_s
            unmoved = None if self.closed_loop else self._unmoved_robot(time_s)
            if unmoved is None:
                # planning mid-walk from the plan's initial rest state would yank the robot back
                return (f"plan {sequence.plan_id} running for {plan_time:.3f} s: waiting for the robot's state "
                        f"on {topic}")
            how = f"from rest: {unmoved}"
        self._waiting_since_s = self._matched_since_s = None
        if joined_late and measured is not None and measured.plan_id == sequence.plan_id \
                and 0.0 < measured.plan_time < plan_time:
            # the robot stopped where the outage left it (the IK held): the rest of the plan runs from
            # there, later by the outage; jumping ahead would put its feet where they have never been
            start_s, plan_time = time_s - measured.plan_time, measured.plan_time
        if joined_late and plan_time >= sequence.duration:
            self._drop(pending)
            self.active = ActivePlan(sequence, start_s, done=True)
            self.get_logger().info(f"plan {sequence.plan_id} ended {plan_time - sequence.duration:.3f} s "
                                   "before this node started: not replayed")
            return ""
        if measured is not None and (self.closed_loop or joined_late):
            state, how = state_from_msg(measured, start_s), f"from the robot's state ({topic})"
            if start_s != pending[1]:
                how += f", {start_s - pending[1]:.3f} s later than planned"
        elif self.active is not None and self.active.last is not None:
            state, how = self.active.last.state_at(time_s - self.active.start_s), "from the previous plan"
        robot = load_robot(sequence.robot)
        x0 = None if state is None else state_vector(state, robot.mass)
        try:
            self._mpc(sequence.robot, next_plan=True).set_sequence(sequence, x0=x0)
        except Exception as error:  # noqa: BLE001  (a plan that cannot be prepared must not stop the robot)
            self._drop(pending)
            running = self.active.sequence.plan_id if self.active is not None else 0
            text = f"plan {sequence.plan_id} could not be prepared ({error!r}); plan {running} stays active"
            self.get_logger().error(text + "\n" + traceback.format_exc())
            self.status_publisher.publish(status_msg(
                SOURCE, time_s, SolverStatus.ERROR, plan_id=sequence.plan_id, active_plan_id=running,
                formulation=self.control, horizon=self.horizon, plan_time=plan_time, plan_duration=sequence.duration,
                error_reason="ocp_prepare_failed", message=text))
            return ""
        self._drop(pending)
        self.robot = robot
        resumed = joined_late and measured is not None and not self.closed_loop
        self.active = ActivePlan(sequence, start_s, hold_at=plan_time if resumed else None)
        self.get_logger().info(f"plan {sequence.plan_id} active from t = {time_s:.3f} s "
                               f"(plan time {plan_time:.3f} s, {how})")
        return ""

    def _drop(self, pending: tuple[ContactSequence, float]) -> None:
        with self._lock:
            if self._pending is pending:
                self._pending = None

    def _warn(self, time_s: float, reason: str, text: str, about: tuple[ContactSequence, float]) -> None:
        """A WARN about ``about`` (sequence, start [s]), with its plan time and duration, so that a
        reader of plan_time >= plan_duration (the plan is done) is never misled by a warning."""
        self.get_logger().warning(text)
        plan_id, plan_time, duration = about[0].plan_id, time_s - about[1], about[0].duration
        self.status_publisher.publish(status_msg(SOURCE, time_s, SolverStatus.WARN, plan_id=plan_id,
                                                 active_plan_id=plan_id, formulation=self.control,
                                                 horizon=self.horizon, plan_time=plan_time,
                                                 plan_duration=duration, error_reason=reason, message=text))

    def _check_age(self, time_s: float, age_s: float, about: tuple[ContactSequence, float]) -> None:
        """Closed loop, report once per outage a tick whose newest measured
        state is older than 3 periods (at least ``STALE_MEASUREMENT_S``) [s]:
        the horizon then starts from where the robot was, not where it is."""
        stale = age_s > max(3.0 / self.rate, STALE_MEASUREMENT_S)
        if stale and not self._stale_reported:
            self._warn(time_s, "stale_measurement", f"re-planning from a measured state {age_s:.3f} s old "
                       f"({TOPIC_MEASURED}): the robot has moved on since", about)
        self._stale_reported = stale

    def tick(self, time_s: float) -> TickReport:
        """One receding-horizon step at absolute time ``time_s`` [s]."""
        if self.timer_driven:
            for problem in self._ticks.event(time_s):
                if self.active is not None and not self.active.done:  # late ticks matter while a plan runs
                    self._warn(time_s, "stalled" if problem.startswith("stalled") else "rate_missed", problem,
                               (self.active.sequence, self.active.start_s))
        waiting = self._activate(time_s)
        active = self.active
        if waiting:  # only a fresh node waits: nothing is active yet
            if time_s - self._waiting_reported_s >= 1.0:
                self._waiting_reported_s = time_s
                with self._lock:
                    pending = self._pending
                self._warn(time_s, "waiting", waiting, pending)
            report = TickReport(time_s, 0, False, False, False, 0.0, False)
            self.reports.append(report)
            return report
        if active is None or active.done:
            report = TickReport(time_s, active.sequence.plan_id if active else 0, False, False, False, 0.0,
                                False)
            self.reports.append(report)
            return report
        sequence = active.sequence
        if active.hold_at is not None and active.last is None:
            active.start_s = time_s - active.hold_at  # no solution yet: the robot still stands there
        plan_time = time_s - active.start_s
        measured = None
        if self.closed_loop:
            with self._lock:
                latest = self._measured
            if latest is not None:
                measured = state_from_msg(latest, active.start_s)
                self._check_age(time_s, plan_time - measured.time, (sequence, active.start_s))
        message, ok, fallback = "", False, False
        iterations, solve_time_s, cost, max_gap = 0, 0.0, 0.0, 0.0
        horizon: CentroidalTrajectory | None = None
        try:
            result = self._mpc(sequence.robot).step(plan_time, measured_state=measured)
            iterations, solve_time_s = int(result.iterations), float(result.solve_time_s)
            cost, max_gap, message = float(result.cost), float(result.max_gap), result.message
            if result.trajectory is not None and result.trajectory.is_finite():
                horizon = result.trajectory
                ok, fallback = bool(result.ok) and not result.fallback, bool(result.fallback)
        except Exception as error:  # noqa: BLE001  (any solver failure becomes a fallback, never a dead node)
            message = f"solver raised: {error!r}"
            if not isinstance(error, LpgError):
                self.get_logger().error(traceback.format_exc())
        if horizon is None and active.last is not None:
            horizon, fallback = tail(active.last, plan_time), True  # the previous plan, shifted
        if ok:
            active.last = horizon
        if horizon is not None and horizon.times[-1] < plan_time - 1e-9:
            horizon = held(horizon, plan_time, 1.0 / self.rate)
        period = 1.0 / self.rate
        active.done = plan_time + period > sequence.duration + 1e-9
        level = SolverStatus.OK if ok else SolverStatus.ERROR
        status = status_msg(SOURCE, time_s, level, plan_id=sequence.plan_id, active_plan_id=sequence.plan_id,
                            formulation=self.control, converged=ok, fallback=fallback, iterations=iterations,
                            solve_time=solve_time_s, cost=cost if np.isfinite(cost) else 0.0,
                            horizon=self.horizon, plan_time=plan_time, plan_duration=sequence.duration,
                            max_gap=max_gap if np.isfinite(max_gap) else 0.0,
                            error_reason="" if ok else "solver_failed",
                            message=message or ("ok" if ok else "solve failed"))
        published = horizon is not None
        if published:
            config = self.robot.config
            reference = horizon.state_at(plan_time)
            points = knot_contact_points(horizon, sequence, config, plan_time)  # the OCP's phase of knot 0
            # the horizon first: the ik steps on the reference and takes its sub-steps on this horizon
            self.trajectory_publisher.publish(
                trajectory_to_msg(horizon, sequence, config, active.start_s, self.world_frame))
            self.reference_publisher.publish(
                state_to_msg(reference, active.start_s, sequence.plan_id, self.world_frame, points))
        else:
            status.message = "solve failed and no previous solution to fall back on: " + status.message
        self.status_publisher.publish(status)
        if not ok:
            self.get_logger().error(f"plan {sequence.plan_id} t = {plan_time:.3f} s: {status.message}")
        report = TickReport(time_s, sequence.plan_id, published, ok, fallback, solve_time_s, active.done)
        self.reports.append(report)
        return report


def parse_args(argv: list[str] | None = None) -> tuple[dict, list[str]]:
    """The parameters the command line sets, and the rest (``--ros-args ...``)."""
    from .process import flag_parser, given

    parser = flag_parser(__doc__)
    parser.add_argument("--robot")
    parser.add_argument("--rate", type=float, help="[Hz]")
    parser.add_argument("--horizon", type=float, help="[s]")
    parser.add_argument("--control", choices=CONTROLS, help="default: config/ocp.yaml's")
    parser.add_argument("--closed-loop", action="store_true", default=None)
    parser.add_argument("--compiled", action="store_true", default=None,
                        help="compiled NLP functions (cached gcc build)")
    args, ros_args = parser.parse_known_args(argv)
    return given(args), ros_args


def main(argv: list[str] | None = None) -> int:
    """Run the node alone: ``python -m centroidal_lpg.nodes.lpg_node --rate 100``."""
    from .process import spin_node

    parameters, ros_args = parse_args(argv)
    return spin_node(LpgNode, ros_args, parameters)


if __name__ == "__main__":
    sys.exit(main())
