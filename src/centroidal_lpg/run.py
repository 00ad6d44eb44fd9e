"""Run the whole pipeline on a scenario and record it:

    python -m centroidal_lpg.run --scenario flat_walk [--robot talos] [--rate 100]
        [--horizon 2.0] [--control forces|wrench] [--bag bags/<name>]
        [--closed-loop] [--sim | --realtime | --processes]

Default (stepped): every node in this process on a MultiThreadedExecutor,
with sim time. The runner publishes ``/clock`` t_k = k / rate, waits until
every node's clock shows t_k, calls the lpg node's tick, then waits until
the IK has consumed the reference and the recorder holds every message
published so far. Runs are therefore deterministic and as fast as the
solver allows. ``--realtime``: same process, wall clock, timers.
``--processes``: one process per node (wall clock), this process only
watches ``lpg/status``. The run ends by itself after the plan's last tick
and prints a summary read back from the bag.

``--sim`` (stepped): the robot is simulated in MuJoCo (the sim node of
:mod:`wb_ik.sim.node`) and the loop is closed: the lpg re-plans from the
sim's ``centroidal_state_measured`` at every tick, the sim's controller
tracks the lpg's ``centroidal_trajectory`` at 500 Hz. The physics owns time:
the runner advances the sim node, whose ``/clock`` every other node
follows, and ticks the lpg at the sim time. The sim's ``joint_states`` is
remapped to ``sim/joint_states`` (the ik node's ``joint_states`` keeps its
name: the IK's whole-body reference). After the plan the sim runs
``SIM_SETTLE_S`` more; the summary adds fall, CoM tracking, foot slip and
the real-time factor.
"""

from __future__ import annotations

import argparse
import faulthandler
import os
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .bag.analysis import RunSummary, summarize_bag
from .nodes.common import TOPIC_STATUS, default_ros_environment
from .scenario import load_scenario

DELIVERY_TIMEOUT_S = 30.0
"""Longest wait for a message to cross DDS before the run is declared stuck [s]."""

SIM_JOINT_STATES = "sim/joint_states"
"""Where the sim node's measured joint states go (``joint_states`` is the IK's)."""

SIM_SETTLE_S = 0.5
"""Simulated time after the plan's end before a --sim run is judged [s]."""


def default_control() -> str:
    """The OCP control of ``config/ocp.yaml``, the lpg node's default too."""
    from .ocp.settings import OcpSettings

    return OcpSettings.from_yaml().control


@dataclass
class RunOptions:
    """Options of one run (the command-line flags)."""

    scenario: str = "flat_walk"
    robot: str = "talos"
    rate: float = 100.0
    horizon: float = 2.0
    control: str = field(default_factory=default_control)
    bag: str = ""
    closed_loop: bool = False
    sim: bool = False
    compiled: bool = False
    max_ticks: int = 0
    domain_id: int | None = None
    extra_nodes: list = field(default_factory=list)

    def bag_path(self) -> Path:
        """Requested bag folder (bags/<scenario>_<time> by default)."""
        if self.bag:
            return Path(self.bag)
        return Path("bags") / f"{Path(self.scenario).stem}_{time.strftime('%Y%m%d_%H%M%S')}"


def _wait(condition, what, timeout_s: float = DELIVERY_TIMEOUT_S, every=None, period_s: float = 0.05) -> None:
    """Poll ``condition`` until true; call ``every`` each ``period_s`` [s] meanwhile.

    Raises:
        TimeoutError: After ``timeout_s`` [s], saying what (``what`` may be a
            callable that describes the missing part); every thread's stack
            is dumped to stderr first.
    """
    deadline = time.monotonic() + timeout_s
    next_call = time.monotonic() + period_s
    while not condition():
        now = time.monotonic()
        if now > deadline:
            faulthandler.dump_traceback(all_threads=True)  # where every thread is stuck
            raise TimeoutError(f"stuck waiting for {what() if callable(what) else what}")
        if every is not None and now >= next_call:
            every()
            next_call = now + period_s
        time.sleep(0.0005)


class SteppedPipeline:
    """All nodes in one process on a MultiThreadedExecutor, stepped sim time.

    Use as a context manager; :meth:`run_plan` ticks until the active plan is
    done. Tests use it directly (``submit`` / ``tick``) to publish plans
    between ticks. With ``options.sim`` the sim node is in the loop and owns
    ``/clock`` (see the module docstring).
    """

    def __init__(self, options: RunOptions, with_ik: bool | None = None) -> None:
        import rclpy
        from rclpy.executors import MultiThreadedExecutor
        from rclpy.parameter import Parameter
        from rosgraph_msgs.msg import Clock

        from .nodes.common import QOS_LATCHED
        from .nodes.contact_sequence_node import ContactSequenceNode
        from .nodes.recorder_node import RecorderNode

        default_ros_environment()
        self.options = options
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=options.domain_id)
        sim = Parameter("use_sim_time", value=True)

        def params(cli_args: list[str] | None = None, **values):
            return dict(context=self.context, cli_args=cli_args,
                        parameter_overrides=[sim] + [Parameter(k, value=v) for k, v in values.items()])
        self._params = params

        self.runner = rclpy.create_node("runner", **params())
        self.sim = None
        self.clock_publisher = None
        if options.sim:
            from wb_ik.sim.node import SimNode

            self.sim = SimNode(**params(["--ros-args", "-r", f"joint_states:={SIM_JOINT_STATES}"],
                                        robot=options.robot, scenario=options.scenario, use_timer=False,
                                        keep_log=True))
        else:
            self.clock_publisher = self.runner.create_publisher(Clock, "/clock", QOS_LATCHED)
            self._publish_clock(0.0)  # latched: every node starts at 0 (sim time before any /clock is 0 too)
        self.recorder = RecorderNode(**params(bag=str(options.bag_path()), discovery_period=0.0))
        self.contact_sequence = ContactSequenceNode(**params(robot=options.robot))
        self.lpg = self._new_lpg()
        self.ik = None
        if with_ik is None:
            with_ik = _wb_ik_available()
        if with_ik:
            from .nodes.ik_node import IkNode

            self.ik = IkNode(**params(robot=options.robot, rate=float(options.rate)))
        from .nodes.viz_node import VizNode

        self.viz = VizNode(**params(robot=options.robot, scenario=options.scenario))
        self.extra = [make(**params()) for make in options.extra_nodes]
        self.nodes = [self.runner, self.recorder, self.contact_sequence, self.lpg] \
            + ([self.ik] if self.ik else []) + [self.viz] + ([self.sim] if self.sim else []) + self.extra
        self.executor = MultiThreadedExecutor(num_threads=4, context=self.context)
        for node in self.nodes:
            self.executor.add_node(node)
        self._thread = threading.Thread(target=self.executor.spin, daemon=True)
        self._thread.start()
        self.time_s = 0.0
        self.ticks = 0
        # lpg ticks that published (a reference and a horizon each), kept by the runner:
        # a restarted lpg node counts from 0 again.
        self.plans_sent = 0
        self._retired: dict[str, int] = {}
        self._wait_for_graph()

    def _new_lpg(self):
        from .nodes.lpg_node import LpgNode

        options = self.options
        return LpgNode(**self._params(rate=float(options.rate), horizon=float(options.horizon),
                                      control=options.control, robot=options.robot,
                                      closed_loop=options.closed_loop or options.sim, compiled=options.compiled,
                                      use_timer=False))

    @property
    def counting_nodes(self) -> list:
        """Nodes whose publishers count messages."""
        return [n for n in self.nodes if hasattr(n, "published")]

    def _publish_clock(self, time_s: float) -> None:
        if self.sim is not None:
            self.sim.publish_clock()  # the physics owns time
            return
        from rosgraph_msgs.msg import Clock

        from .nodes.conversions import time_to_msg

        self.clock_publisher.publish(Clock(clock=time_to_msg(time_s)))

    def _wait_for_graph(self) -> None:
        # The recorder must be subscribed to every publisher before the first
        # message, or volatile messages would be lost.
        topics = {t for node in self.counting_nodes for t in node.published}

        def ready() -> bool:
            self.recorder.discover()
            if not topics <= set(self.recorder.counts):
                return False
            # matched = discovered: the recorder's subscriptions included, not just any subscriber
            return all(0 < node.count_subscribers(p.topic_name) <= p.get_subscription_count()
                       for node in self.counting_nodes for p in node.publishers if p.topic_name in topics)
        _wait(ready, f"the recorder to subscribe to {sorted(topics)}")

    def _published(self) -> dict[str, int]:
        total = dict(self._retired)
        for node in self.counting_nodes:
            for topic, count in node.published.items():
                total[topic] = total.get(topic, 0) + count
        return total

    def settle(self) -> None:
        """Wait until the IK (and the sim) consumed every reference and the
        recorder holds every message published so far."""
        if self.ik is not None:
            _wait(lambda: self.ik.steps + self.ik.ignored >= self.plans_sent, "the IK to take the references")
            joint_states = self.ik.published.get("/joint_states", 0)
            _wait(lambda: self.viz.frames >= joint_states, "the viz node to draw every joint state")
        if self.sim is not None:
            _wait(lambda: self.sim.trajectory_messages >= self.plans_sent,
                  "the sim node to take the horizons")

        def recorded() -> bool:
            self.recorder.discover()
            counts = self.recorder.counts
            return all(counts.get(t, 0) >= n for t, n in self._published().items())
        _wait(recorded, "the recorder to receive every message")

    def set_time(self, time_s: float) -> None:
        """Advance sim time to ``time_s`` [s] and wait until every node sees it.

        With the sim: the physics runs to ``time_s`` (publishing its
        measurements every publish period) and its own time is the new time.
        """
        if self.sim is not None:
            period = self.sim.publish_period
            while self.sim.time_s < time_s - 0.5 * self.sim.simulator.timestep:
                self.sim.advance(min(period, time_s - self.sim.time_s))
            time_s = self.sim.time_s
        self.time_s = time_s
        self._publish_clock(time_s)
        target = int(round(time_s * 1e9))

        def behind() -> list[str]:
            return [n.get_name() for n in self.nodes if n.get_clock().now().nanoseconds < target]
        # rclpy's time source takes /clock best effort with depth 1: publish again until every node has it
        _wait(lambda: not behind(), lambda: f"the clocks of {behind()} to reach {time_s:.3f} s",
              every=lambda: self._publish_clock(time_s))

    def tick(self):
        """One lpg tick at the next k / rate; returns its TickReport."""
        from .nodes.conversions import time_from_msg

        # after an lpg outage the next tick is the first one not in the past
        self.ticks = max(self.ticks, int(np.ceil(self.time_s * self.options.rate - 1e-6)))
        self.set_time(self.ticks / self.options.rate)
        if self.sim is not None:
            # closed loop: the lpg plans from the measurement taken at this very time
            _wait(lambda: self.lpg._measured is not None
                  and time_from_msg(self.lpg._measured.header.stamp) >= self.time_s - 1e-9,
                  "the lpg node to receive the measured state")
        report = self.lpg.tick(self.time_s)
        self.plans_sent += bool(report.published)
        self.ticks += 1
        self.settle()
        return report

    def submit_scenario(self, name: str):
        """Publish a scenario through the contact_sequence node and wait until
        the lpg node (and the sim) hold it."""
        sequence = self.contact_sequence.submit_scenario(name)
        self.settle()
        if sequence is not None:
            _wait(lambda: self.lpg._pending is not None or (
                self.lpg.active is not None and self.lpg.active.sequence.plan_id == sequence.plan_id),
                "the lpg node to receive the sequence")
            if self.sim is not None:
                _wait(lambda: self.sim.sequence is not None and self.sim.sequence.plan_id == sequence.plan_id,
                      "the sim node to receive the sequence")
                self.sim.publish(self.sim.simulator.measure())  # standing on the first placements: the t = 0 state
                self.settle()
        return sequence

    def restart_lpg(self, outage_s: float = 0.0) -> float:
        """Fault injection: destroy the lpg node and start a new one.

        The new node gets the running plan from ``contact_sequence``
        (transient local); with the sim, the physics then runs ``outage_s``
        [s] with no lpg tick (the controller tracks the last horizon it got).

        Returns:
            Wall time to build the new node [s].
        """
        old = self.lpg
        for topic, count in old.published.items():
            self._retired[topic] = self._retired.get(topic, 0) + count
        self.executor.remove_node(old)
        self.nodes.remove(old)
        old.destroy_node()
        start = time.perf_counter()
        self.lpg = self._new_lpg()
        build_s = time.perf_counter() - start
        self.nodes.insert(3, self.lpg)
        self.executor.add_node(self.lpg)
        self._wait_for_graph()
        _wait(lambda: self.lpg._pending is not None, "the restarted lpg node to receive the running plan")
        if outage_s > 0:
            self.set_time(self.time_s + outage_s)  # with the sim, set_time keeps time_s at the physics' time
        self.settle()
        return build_s

    def run_plan(self, progress: bool = True) -> None:
        """Tick until the active plan is done (or ``max_ticks``, or a fall in
        the sim); with the sim, then simulate ``SIM_SETTLE_S`` more."""
        from tqdm import tqdm

        pending = self.lpg._pending
        duration = pending[0].duration if pending else 0.0
        total = int(duration * self.options.rate) + 1
        bar = tqdm(total=total, desc="lpg ticks", unit="tick", disable=not progress, leave=False)
        while not self.lpg.done:
            self.tick()
            bar.update()
            if self.options.max_ticks and self.ticks >= self.options.max_ticks:
                break
            if self.sim is not None and self.sim.fell:
                break
        bar.close()
        if self.sim is not None and not self.sim.fell and self.sim.sequence is not None:
            end = self.sim.start_s + self.sim.sequence.duration
            self.set_time(max(self.time_s, end) + SIM_SETTLE_S)
            self.settle()

    def close(self) -> Path:
        """Stop everything, finish the bag (also after a failed run); returns its path."""
        try:
            self.settle()
        except TimeoutError as error:
            print(f"closing the bag anyway: {error}", file=sys.stderr)
        self.executor.shutdown()
        self._thread.join(timeout=10)
        self.recorder.close()
        for node in self.nodes:
            node.destroy_node()
        self.context.try_shutdown()
        return self.recorder.bag_path

    def __enter__(self) -> "SteppedPipeline":
        return self

    def __exit__(self, *exc) -> None:
        if self.context.ok():
            self.close()


def _wb_ik_available() -> bool:
    try:
        import wb_ik  # noqa: F401  (the IK library is written in parallel)
    except ImportError:
        return False
    return hasattr(wb_ik, "WholeBodyIk")


def run_stepped(options: RunOptions) -> Path:
    """The default mode; returns the bag path."""
    pipeline = SteppedPipeline(options)
    try:
        if pipeline.ik is None:
            print("note: wb_ik is not installed yet: running without the ik node", file=sys.stderr)
        if pipeline.submit_scenario(options.scenario) is None:
            raise SystemExit(f"scenario rejected: {pipeline.contact_sequence.rejected[-1]}")
        pipeline.run_plan()
    finally:
        bag = pipeline.close()
    return bag


@dataclass(frozen=True)
class SimRunResult:
    """How the simulated robot did in a ``--sim`` run.

    Attributes:
        metrics: :class:`wb_ik.sim.closed_loop.RunMetrics` of the physics log
            (its CoM error is to the reference the controller tracked, i.e.
            the lpg's latest horizon: the loop's tracking error).
        survived: :func:`wb_ik.sim.closed_loop.survived` (no fall, every
            touch-down within 5 cm of its placement, at rest over the last
            support at the end).
        fell: The robot fell.
        fall_time_s: When [s] (nan if it did not).
        sim_time_s: Simulated time [s].
        wall_time_s: Wall time of the whole stepped loop (every node) [s].
    """

    metrics: object
    survived: bool
    fell: bool
    fall_time_s: float
    sim_time_s: float
    wall_time_s: float

    @property
    def realtime_factor(self) -> float:
        """Simulated time / wall time of the whole loop [-]."""
        return self.sim_time_s / self.wall_time_s if self.wall_time_s > 0 else float("nan")

    def format(self) -> str:
        """Human-readable summary."""
        m = self.metrics
        verdict = (f"FELL at t = {self.fall_time_s:.2f} s" if self.fell else
                   "walk completed" if self.survived else "did not fall, but not at rest on its footholds")
        return "\n".join([
            f"simulation: {verdict} ({self.sim_time_s:.2f} s simulated at {m.physics_rate:.0f} Hz, "
            f"real-time factor {self.realtime_factor:.2f} for the whole loop)",
            f"  CoM tracking error (measured vs lpg reference): max {1e3 * m.max_com_error:.1f} mm, "
            f"final {1e3 * m.final_com_error:.1f} mm",
            f"  foot slip in contact: max {1e3 * m.max_foot_slip:.1f} mm; touch-downs within "
            f"{1e3 * m.max_placement_error:.1f} mm of their placements",
            f"  end: CoM {1e3 * m.final_support_margin:.1f} mm inside the last support, "
            f"moving at {1e3 * m.final_com_speed:.1f} mm/s"])


def sim_result(pipeline: SteppedPipeline, wall_time_s: float) -> SimRunResult:
    """Judge the simulated run of a ``--sim`` pipeline."""
    from wb_ik.sim.closed_loop import metrics, survived

    sim = pipeline.sim
    log = sim.log
    duration = sim.sequence.duration + SIM_SETTLE_S
    log.wall_time_s = wall_time_s
    result = metrics(log, sim.sequence, duration, sim.simulator.timestep)
    sim_time = log.times[-1] - log.times[0] + sim.simulator.timestep
    return SimRunResult(result, survived(result), log.fell, log.fall_time, sim_time, wall_time_s)


def run_sim(options: RunOptions) -> tuple[Path, SimRunResult]:
    """Stepped run with the robot in MuJoCo, closed loop; returns the bag
    path and how the robot did."""
    pipeline = SteppedPipeline(options)
    try:
        if pipeline.submit_scenario(options.scenario) is None:
            raise SystemExit(f"scenario rejected: {pipeline.contact_sequence.rejected[-1]}")
        start = time.perf_counter()
        pipeline.run_plan()
        result = sim_result(pipeline, time.perf_counter() - start)
    finally:
        bag = pipeline.close()
    return bag, result


def run_realtime(options: RunOptions) -> Path:
    """All nodes in this process, wall clock and timers."""
    import rclpy
    from rclpy.executors import MultiThreadedExecutor
    from rclpy.parameter import Parameter

    from .nodes.contact_sequence_node import ContactSequenceNode
    from .nodes.lpg_node import LpgNode
    from .nodes.recorder_node import RecorderNode

    default_ros_environment()
    rclpy.init()
    recorder = RecorderNode(parameter_overrides=[Parameter("bag", value=str(options.bag_path()))])
    lpg = LpgNode(parameter_overrides=[Parameter(k, value=v) for k, v in dict(
        rate=float(options.rate), horizon=float(options.horizon), control=options.control,
        robot=options.robot, closed_loop=options.closed_loop, compiled=options.compiled).items()])
    nodes = [recorder, lpg]
    if _wb_ik_available():
        from .nodes.ik_node import IkNode

        nodes.append(IkNode(parameter_overrides=[Parameter("robot", value=options.robot),
                                                 Parameter("rate", value=float(options.rate))]))
    from .nodes.viz_node import VizNode

    nodes.append(VizNode(parameter_overrides=[Parameter("robot", value=options.robot),
                                              Parameter("scenario", value=options.scenario)]))
    executor = MultiThreadedExecutor(num_threads=4)
    for node in nodes:
        executor.add_node(node)
    deadline = time.monotonic() + 2.0
    while time.monotonic() < deadline:  # let the recorder discover the publishers
        executor.spin_once(timeout_sec=0.05)
    sequence_node = ContactSequenceNode(parameter_overrides=[Parameter("robot", value=options.robot),
                                                             Parameter("scenario", value=options.scenario)])
    executor.add_node(sequence_node)
    nodes.append(sequence_node)
    try:
        while not lpg.done:
            executor.spin_once(timeout_sec=0.1)
        deadline = time.monotonic() + 0.5
        while time.monotonic() < deadline:  # the last messages reach the recorder
            executor.spin_once(timeout_sec=0.05)
    finally:
        executor.shutdown()
        recorder.close()
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
    return recorder.bag_path


def run_processes(options: RunOptions) -> Path:
    """One process per node; returns the bag path."""
    import rclpy
    from lpg_msgs.msg import SolverStatus

    from .bag.writer import fresh_bag_path
    from .nodes.common import QOS_STREAM
    from .nodes.process import stop_processes

    default_ros_environment()
    bag = fresh_bag_path(options.bag_path())
    python = [sys.executable, "-m"]
    # (command, topic whose first publisher means the node is ready): each node
    # creates its publishers after building its solver; the plan goes last.
    commands = [
        (python + ["centroidal_lpg.nodes.recorder_node", "--bag", str(bag)], "/rosout"),
        (python + ["centroidal_lpg.nodes.lpg_node", "--robot", options.robot, "--rate", str(options.rate),
                   "--horizon", str(options.horizon), "--control", options.control]
         + (["--closed-loop"] if options.closed_loop else []) + (["--compiled"] if options.compiled else []),
         "/centroidal_reference"),
    ]
    if _wb_ik_available():
        commands.append((python + ["centroidal_lpg.nodes.ik_node", "--robot", options.robot,
                                   "--rate", str(options.rate)], "/joint_states"))
    commands.append((python + ["centroidal_lpg.nodes.viz_node", "--robot", options.robot,
                               "--scenario", options.scenario], "/robot_description"))
    commands.append((python + ["centroidal_lpg.nodes.contact_sequence_node", "--robot", options.robot,
                               "--scenario", options.scenario, "--start-delay", "1.5"], "/contact_sequence"))
    rclpy.init()
    watcher = rclpy.create_node("run_watcher")
    statuses: list[SolverStatus] = []
    watcher.create_subscription(SolverStatus, TOPIC_STATUS, statuses.append, QOS_STREAM)
    processes: list[subprocess.Popen] = []
    try:
        for command, ready_topic in commands:
            before = watcher.count_publishers(ready_topic)
            processes.append(subprocess.Popen(command, env=os.environ.copy()))
            deadline = time.monotonic() + 120.0
            while watcher.count_publishers(ready_topic) <= before and time.monotonic() < deadline:
                rclpy.spin_once(watcher, timeout_sec=0.05)
                if processes[-1].poll() is not None:
                    raise SystemExit(f"{' '.join(command)} exited early")
        time.sleep(0.5)  # the recorder discovers new topics every 0.1 s
        while True:
            rclpy.spin_once(watcher, timeout_sec=0.1)
            lpg = [s for s in statuses if s.source == "lpg"]
            if lpg and lpg[-1].plan_time + 1.0 / options.rate > lpg[-1].plan_duration + 1e-9:
                break
            if any(p.poll() is not None for p in processes):
                raise SystemExit("a node process exited early")
        time.sleep(0.5)
    finally:
        stop_processes(processes[::-1])  # the recorder stops last
        watcher.destroy_node()
        rclpy.try_shutdown()
    return bag


def parse_args(argv: list[str] | None = None) -> tuple[RunOptions, str]:
    """Options and mode (stepped | realtime | processes) from the command line."""
    parser = argparse.ArgumentParser(prog="python -m centroidal_lpg.run", description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="flat_walk", help="name in config/scenarios or a YAML path")
    parser.add_argument("--robot", help="default: the scenario's robot")
    parser.add_argument("--rate", type=float, default=100.0, help="lpg tick rate [Hz]")
    parser.add_argument("--horizon", type=float, default=2.0, help="receding horizon [s]")
    parser.add_argument("--control", choices=("forces", "wrench"), help="default: config/ocp.yaml's")
    parser.add_argument("--bag", default="", help="bag folder (default bags/<scenario>_<date>)")
    parser.add_argument("--closed-loop", action="store_true",
                        help="lpg re-plans from centroidal_state_measured")
    parser.add_argument("--compiled", action="store_true",
                        help="lpg evaluates the OCP as compiled C (2x faster ticks; first run builds it with gcc)")
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--sim", action="store_true",
                      help="stepped, the robot simulated in MuJoCo, closed loop (implies --closed-loop)")
    mode.add_argument("--realtime", action="store_true", help="wall clock, one process")
    mode.add_argument("--processes", action="store_true", help="one process per node, wall clock")
    args = parser.parse_args(argv)
    robot = args.robot or load_scenario(args.scenario).sequence.robot
    options = RunOptions(args.scenario, robot, args.rate, args.horizon, args.control or default_control(),
                         args.bag, args.closed_loop or args.sim, args.sim, args.compiled)
    mode = "processes" if args.processes else "realtime" if args.realtime else "sim" if args.sim else "stepped"
    return options, mode


def main(argv: list[str] | None = None) -> int:
    """Run, print the summary; exit code 1 when a --sim robot did not complete its walk."""
    options, mode = parse_args(argv)
    start = time.perf_counter()
    result: SimRunResult | None = None
    if mode == "sim":
        bag, result = run_sim(options)
    else:
        bag = {"stepped": run_stepped, "realtime": run_realtime, "processes": run_processes}[mode](options)
    summary: RunSummary = summarize_bag(bag)
    print(summary.format(f"{mode} run, {time.perf_counter() - start:.1f} s wall"))
    if result is not None:
        print(result.format())
        return 0 if result.survived else 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
