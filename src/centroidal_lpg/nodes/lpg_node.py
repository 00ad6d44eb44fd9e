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
``contact_sequence`` (transient local) and picks it up at its current plan
time: in closed loop from the newest measured state (it waits, with a WARN
status, until one arrives), in open loop by re-deriving the plan's own state
there (:meth:`RecedingHorizon.catch_up`), since an open-loop plan depends on
nothing but the sequence and the time.

Plans arriving faster than the ticks never queue: the subscription keeps
only the newest, each tick activates at most one plan and runs one solve,
and ``lpg/status.active_plan_id`` names the plan solved.

Time is injectable: with ``use_timer = false`` the owner calls
:meth:`LpgNode.tick` with the (sim) time; otherwise a timer at ``rate``
calls it with the node's clock.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import threading
import traceback

import numpy as np
from lpg_msgs.msg import CentroidalState as CentroidalStateMsg
from lpg_msgs.msg import CentroidalTrajectory as CentroidalTrajectoryMsg
from lpg_msgs.msg import ContactSequence as ContactSequenceMsg
from lpg_msgs.msg import SolverStatus

from ..contacts import ContactSequence
from ..exceptions import ConfigError, LpgError
from ..mpc import RecedingHorizon, state_vector, tail
from ..ocp import OcpSettings
from ..robot import RobotModel, load_robot
from ..trajectory import CentroidalTrajectory
from .common import (CountingNode, QOS_LATCHED, QOS_STREAM, TOPIC_MEASURED, TOPIC_REFERENCE, TOPIC_SEQUENCE,
                     TOPIC_STATUS, TOPIC_TRAJECTORY, now_s, status_msg)
from .conversions import (contact_points_world, sequence_from_msg, state_from_msg, state_is_finite,
                          state_to_msg, trajectory_to_msg)

SOURCE = "lpg"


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
        trajectory.mass, trajectory.plan_id)


@dataclasses.dataclass
class ActivePlan:
    """The plan being executed.

    Attributes:
        sequence: Its contact sequence.
        start_s: Absolute time of its start (the ContactSequence stamp) [s].
        last: Last good horizon solution, for the fallback.
        done: True after its last tick.
    """

    sequence: ContactSequence
    start_s: float
    last: CentroidalTrajectory | None = None
    done: bool = False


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

    Parameters (ROS):
        rate (float): Tick rate [Hz] (default 100).
        horizon (float): Horizon length [s] (default 2.0).
        control (str): ``forces`` or ``wrench``.
        robot (str): Robot used until a sequence names another.
        closed_loop (bool): Re-plan from ``centroidal_state_measured``.
        compiled (bool): Compiled NLP functions (``OcpSettings.compiled``:
            ~2x faster ticks; the first start on a machine spends seconds to a
            minute in gcc, later starts load the cached library). Without a C
            compiler the node logs a warning and runs interpreted.
        world_frame (str): Frame of the outputs [world].
        use_timer (bool): Tick from a timer on the node's clock (false: the
            owner calls :meth:`tick`).
    """

    def __init__(self, **node_options) -> None:
        super().__init__("lpg", **node_options)
        self.rate = float(self.declare_parameter("rate", 100.0).value)
        self.horizon = float(self.declare_parameter("horizon", 2.0).value)
        self.control = str(self.declare_parameter("control", "wrench").value)
        self.robot_name = str(self.declare_parameter("robot", "talos").value)
        self.closed_loop = bool(self.declare_parameter("closed_loop", False).value)
        self.world_frame = str(self.declare_parameter("world_frame", "world").value)
        use_timer = bool(self.declare_parameter("use_timer", True).value)
        compiled = bool(self.declare_parameter("compiled", False).value)
        self.settings = OcpSettings.from_yaml(control=self.control, compiled=compiled)
        self._horizons: dict[str, RecedingHorizon] = {}
        self.robot: RobotModel = load_robot(self.robot_name)
        # Build the OCP before the first tick, and before the publishers exist:
        # their appearance in the graph tells a runner that the node is ready.
        self._mpc(self.robot_name)
        self.trajectory_publisher = self.create_publisher(CentroidalTrajectoryMsg, TOPIC_TRAJECTORY, QOS_STREAM)
        self.reference_publisher = self.create_publisher(CentroidalStateMsg, TOPIC_REFERENCE, QOS_STREAM)
        self.status_publisher = self.create_publisher(SolverStatus, TOPIC_STATUS, QOS_STREAM)
        self.create_subscription(ContactSequenceMsg, TOPIC_SEQUENCE, self._on_sequence, QOS_LATCHED)
        if self.closed_loop:
            self.create_subscription(CentroidalStateMsg, TOPIC_MEASURED, self._on_measured, QOS_STREAM)
        self._lock = threading.Lock()
        self._pending: tuple[ContactSequence, float] | None = None
        self._measured: CentroidalStateMsg | None = None
        self.active: ActivePlan | None = None
        self.superseded = 0
        self.reports: list[TickReport] = []
        self.timer_driven = use_timer
        if use_timer:
            self.create_timer(1.0 / self.rate, lambda: self.tick(now_s(self)))

    def _mpc(self, robot_name: str) -> RecedingHorizon:
        if robot_name not in self._horizons:
            robot = load_robot(robot_name)
            try:
                horizon = RecedingHorizon(robot, self.settings, horizon_s=self.horizon)
            except ConfigError as error:
                if not self.settings.compiled:
                    raise
                self.get_logger().warning(f"{error}; running the OCP interpreted")
                self.settings = dataclasses.replace(self.settings, compiled=False)
                horizon = RecedingHorizon(robot, self.settings, horizon_s=self.horizon)
            self._horizons[robot_name] = horizon
        return self._horizons[robot_name]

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

    @property
    def done(self) -> bool:
        """True when the active plan is done and no other plan waits."""
        return self.active is not None and self.active.done and self._pending is None

    def _activate(self, time_s: float) -> tuple[str, bool]:
        """Switch to the newest pending plan if its start has come.

        Returns:
            Why a plan that is due stays pending ('' when none waits or it
            was activated), and whether the plan was caught up open loop.
        """
        with self._lock:
            pending = self._pending
            if pending is None or pending[1] > time_s + 1e-9:
                return "", False
            measured = self._measured
        sequence, start_s = pending
        plan_time = time_s - start_s
        # A fresh node (first start or restart) meeting a plan that is already
        # running has no state of its own to continue from.
        joined_late = self.active is None and plan_time > 1.0 / self.rate + 1e-9
        if joined_late and self.closed_loop and measured is None:
            # planning mid-walk from the plan's initial rest state would yank the robot back
            return f"plan {sequence.plan_id} running for {plan_time:.3f} s: waiting for a measured state", False
        state = None
        if measured is not None:
            state = state_from_msg(measured, start_s)
        elif self.active is not None and self.active.last is not None:
            state = self.active.last.state_at(time_s - self.active.start_s)
        robot = load_robot(sequence.robot)
        x0 = None if state is None else state_vector(state, robot.mass)
        mpc = self._mpc(sequence.robot)
        mpc.set_sequence(sequence, x0=x0)
        caught_up = joined_late and state is None
        if caught_up:
            # on a wall clock the catch-up takes time: catch up to the clock, not to the tick's start
            caught = mpc.catch_up((lambda: now_s(self) - start_s) if self.timer_driven else (lambda: plan_time))
            if caught is not None and not caught.ok:
                return f"plan {sequence.plan_id}: catching up to {plan_time:.3f} s failed: {caught.message}", False
        with self._lock:
            if self._pending is pending:
                self._pending = None
        self.robot = robot
        self.active = ActivePlan(sequence, start_s)
        how = ("from the measured state" if measured is not None else
               "caught up open loop" if joined_late else "from the previous plan" if state is not None
               else "from rest")
        self.get_logger().info(f"plan {sequence.plan_id} active from t = {time_s:.3f} s "
                               f"(plan time {plan_time:.3f} s, {how})")
        return "", caught_up

    def tick(self, time_s: float) -> TickReport:
        """One receding-horizon step at absolute time ``time_s`` [s]."""
        waiting, caught_up = self._activate(time_s)
        if caught_up and self.timer_driven:
            time_s = now_s(self)  # the catch-up took wall time: plan from now, not from the tick's start
        active = self.active
        if waiting:  # only a fresh node waits: nothing is active yet
            with self._lock:
                sequence, start_s = self._pending
            self.status_publisher.publish(status_msg(
                SOURCE, time_s, SolverStatus.WARN, plan_id=sequence.plan_id, formulation=self.control,
                horizon=self.horizon, plan_time=time_s - start_s, plan_duration=sequence.duration,
                error_reason="waiting", message=waiting))
            report = TickReport(time_s, 0, False, False, False, 0.0, False)
            self.reports.append(report)
            return report
        if active is None or active.done:
            report = TickReport(time_s, active.sequence.plan_id if active else 0, False, False, False, 0.0,
                                False)
            self.reports.append(report)
            return report
        sequence = active.sequence
        plan_time = time_s - active.start_s
        measured = None
        if self.closed_loop:
            with self._lock:
                latest = self._measured
            if latest is not None:
                measured = state_from_msg(latest, active.start_s)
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
            points = contact_points_world(sequence, config, plan_time)
            self.reference_publisher.publish(
                state_to_msg(reference, active.start_s, sequence.plan_id, self.world_frame, points))
            self.trajectory_publisher.publish(
                trajectory_to_msg(horizon, sequence, config, active.start_s, self.world_frame))
        else:
            status.message = "solve failed and no previous solution to fall back on: " + status.message
        self.status_publisher.publish(status)
        if not ok:
            self.get_logger().error(f"plan {sequence.plan_id} t = {plan_time:.3f} s: {status.message}")
        report = TickReport(time_s, sequence.plan_id, published, ok, fallback, solve_time_s, active.done)
        self.reports.append(report)
        return report


def main(argv: list[str] | None = None) -> int:
    """Run the node alone: ``python -m centroidal_lpg.nodes.lpg_node --rate 100``."""
    from .process import spin_node

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="talos")
    parser.add_argument("--rate", type=float, default=100.0, help="[Hz]")
    parser.add_argument("--horizon", type=float, default=2.0, help="[s]")
    parser.add_argument("--control", choices=("forces", "wrench"), default="forces")
    parser.add_argument("--closed-loop", action="store_true")
    parser.add_argument("--compiled", action="store_true", help="compiled NLP functions (cached gcc build)")
    args, ros_args = parser.parse_known_args(argv)
    return spin_node(LpgNode, ros_args, {"robot": args.robot, "rate": args.rate, "horizon": args.horizon,
                                         "control": args.control, "closed_loop": args.closed_loop,
                                         "compiled": args.compiled})


if __name__ == "__main__":
    sys.exit(main())
