"""The whole suite as a service that waits for plans (``make serve``):

    python -m centroidal_lpg.serve [--robot talos] [--rate 100] [--horizon 2.0]
        [--params-file config/params/example.yaml]
        [--control wrench] [--bag bags/serve_<date>] [--single-process]
        [--scenario NAME] [--sim] [--live-port 8765] [--compiled] [--max-restarts 3]

Starts contact_sequence, lpg, ik, recorder and viz on the wall clock
(``--sim`` adds the MuJoCo sim in closed loop, which then needs
``--scenario`` to place the robot, and every node but the recorder follows
the sim's ``/clock``: the physics owns time), prints one line starting with ``serve: ready for
plans`` once every node is up and the recorder is subscribed to every topic,
then waits for plans on ``contact_plan`` until SIGINT or SIGTERM; it then
stops every node within ``STOP_TIMEOUT_S``, upstream first (contact_sequence,
then the lpg, then the ik once it has answered the lpg's last reference,
the recorder last, which closes the bag), and prints ``serve: bag <path>``.

By default each node runs in its own process, supervised: a node that dies
is reported (a line ``serve: node <name> died (exit <code>)`` and a
``lpg/status`` ERROR from source ``serve``, ``error_reason = node_died``)
and restarted, at most ``--max-restarts`` times per node; the others keep
running. A restarted recorder writes a new bag beside the first.
``--single-process`` runs every node in this process instead (no
supervision: a node's callbacks catch their own errors).
"""

from __future__ import annotations

import argparse
import ctypes
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import rclpy
from lpg_msgs.msg import CentroidalState, SolverStatus
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from .bag.writer import fresh_bag_path
from .nodes.common import (QOS_STREAM, TOPIC_IK_STATE, TOPIC_PLAN, TOPIC_REFERENCE, TOPIC_STATUS,
                           default_ros_environment, now_s, status_msg)

STOP_TIMEOUT_S = 10.0
"""Longest time from SIGINT / SIGTERM to every node stopped and the bag closed [s]."""
START_TIMEOUT_S = 180.0
"""Longest start of one node (the lpg compiles its OCP on a machine's first run) [s]."""
DRAIN_TIMEOUT_S = 2.0
"""Longest wait, once the lpg has stopped, for the ik to answer its last reference [s]."""
SIM_MIN_LEAD_S = 0.1
"""With --sim, the smallest lead of the physics over the lpg's newest horizon [s] (2 periods above 20 Hz)."""
DEFAULT_RATE = 100.0
"""The lpg's rate when neither the command line nor a params file sets it [Hz] (its parameter's default)."""
DEFAULT_HORIZON = 2.0
"""The same for the receding horizon [s]."""
READY_LINE = "serve: ready for plans"
SOURCE = "serve"


@dataclass(frozen=True)
class ServeOptions:
    """The command-line options."""

    robot: str = "talos"
    rate: float = DEFAULT_RATE
    horizon: float = DEFAULT_HORIZON
    control: str = ""
    bag: str = ""
    single_process: bool = False
    scenario: str = ""
    sim: bool = False
    live_port: int = 8765
    compiled: bool = False
    max_restarts: int = 3
    params_file: str = ""
    given: frozenset[str] = frozenset({"rate", "horizon"})
    """The options the command line gave: only those override a params file's values."""
    planner: bool = False
    """Run the contact_planner node too (terrain and goal in, plans out)."""

    def flags(self, *names: str) -> list[str]:
        """``--rate 100`` etc. for a node's command line, only for the options the command line gave."""
        return [flag for name in names if name in self.given for flag in (f"--{name}", str(getattr(self, name)))]

    def bag_path(self) -> Path:
        """Requested bag folder (bags/serve_<date> by default)."""
        return Path(self.bag) if self.bag else Path("bags") / f"serve_{time.strftime('%Y%m%d_%H%M%S')}"


@dataclass
class NodeProcess:
    """One supervised node process.

    Attributes:
        name: Node name (for people).
        command: Its command line.
        ready_topic: A topic the node publishes once it is ready.
        process: The running process.
        restarts: How often it was restarted.
    """

    name: str
    command: list[str]
    ready_topic: str
    process: subprocess.Popen | None = None
    restarts: int = 0


def _die_with_parent() -> None:
    pr_set_pdeathsig = 1
    ctypes.CDLL("libc.so.6", use_errno=True).prctl(pr_set_pdeathsig, signal.SIGTERM)


def _say(text: str) -> None:
    print(f"serve: {text}", flush=True)


def node_processes(options: ServeOptions, bag: Path) -> list[NodeProcess]:
    """The suite's nodes in start order: the recorder first (it records
    everything), contact_sequence last (the scenario given at start is
    admitted once every node can take it), but for the sim, which starts
    after it: its time runs once the latched sequence reached it, and every
    other node has had the plan since before that."""
    python = [sys.executable, "-m"]
    control = ["--control", options.control] if options.control else []
    # with the sim, the physics owns time: every node but the recorder follows its /clock
    follow = ["-p", "use_sim_time:=true"] if options.sim else []
    follow += ["--params-file", options.params_file] if options.params_file else []
    follow = ["--ros-args", *follow] if follow else []
    lpg = (python + ["centroidal_lpg.nodes.lpg_node", "--robot", options.robot, *options.flags("rate", "horizon")] + control
           + (["--closed-loop"] if options.sim else []) + (["--compiled"] if options.compiled else []) + follow)
    nodes = [
        NodeProcess("recorder", python + ["centroidal_lpg.nodes.recorder_node", "--bag", str(bag),
                                          "--live-port", str(options.live_port)], "/rosout"),
        NodeProcess("lpg", lpg, "/centroidal_reference"),
        NodeProcess("ik", python + ["centroidal_lpg.nodes.ik_node", "--robot", options.robot,
                                    *options.flags("rate")] + follow, "/joint_states"),
        NodeProcess("viz", python + ["centroidal_lpg.nodes.viz_node", "--robot", options.robot,
                                     "--scenario", options.scenario] + follow, "/robot_description"),
    ]
    nodes.append(NodeProcess("contact_sequence", python + [
        "centroidal_lpg.nodes.contact_sequence_node", "--robot", options.robot, "--scenario", options.scenario,
        "--start-delay", "1.0", *options.flags("horizon")] + follow, "/contact_sequence"))
    if options.planner:
        nodes.append(NodeProcess("contact_planner", python + ["centroidal_lpg.nodes.contact_planner_node", "--robot",
                                                              options.robot] + follow, "/contact_plan"))
    if options.sim:
        # its time stays at 0 until the scenario's sequence (the plan is timed on the physics' clock), and
        # never runs more than two lpg periods ahead of the lpg's newest horizon (a loaded machine slows the
        # loop down instead of leaving the robot on a stale horizon)
        lead = max(SIM_MIN_LEAD_S, 2.0 / options.rate)
        nodes.append(NodeProcess("sim", python + ["wb_ik.sim.node", "--robot", options.robot, "--scenario",
                                                  options.scenario, "--wait-for-sequence", "--planner-lead",
                                                  str(lead), "--ros-args", "-r", "joint_states:=sim/joint_states"],
                                 "/centroidal_state_measured"))
    return nodes


class Supervisor:
    """Starts, watches, restarts and stops the node processes.

    Args:
        options: The command-line options.
        watcher: An rclpy node of this process (graph queries and status).
    """

    def __init__(self, options: ServeOptions, watcher: Node) -> None:
        self.options = options
        self.watcher = watcher
        self.bags = [fresh_bag_path(options.bag_path())]
        self.nodes = node_processes(options, self.bags[0])
        self.status = watcher.create_publisher(SolverStatus, TOPIC_STATUS, QOS_STREAM)
        self.deaths = 0

    def _spawn(self, node: NodeProcess, timeout_s: float = START_TIMEOUT_S) -> None:
        before = self.watcher.count_publishers(node.ready_topic)
        # its own process group: a Ctrl-C reaches this supervisor only, which stops the nodes in order;
        # and the node gets SIGTERM if this process dies (no orphans on the DDS domain)
        node.process = subprocess.Popen(node.command, env=os.environ.copy(), process_group=0,
                                        preexec_fn=_die_with_parent)
        deadline = time.monotonic() + timeout_s
        while self.watcher.count_publishers(node.ready_topic) <= before:
            rclpy.spin_once(self.watcher, timeout_sec=0.05)
            if node.process.poll() is not None:
                raise RuntimeError(f"node {node.name} exited during its start (exit {node.process.returncode})")
            if time.monotonic() > deadline:
                raise RuntimeError(f"node {node.name} did not start within {timeout_s:.0f} s")

    def start(self) -> None:
        """Start every node in order, each once the previous one is ready."""
        for node in self.nodes:
            self._spawn(node)

    def check(self) -> None:
        """Report and restart a node that died (bounded)."""
        for node in self.nodes:
            code = node.process.poll() if node.process is not None else None
            if code is None:
                continue
            self.deaths += 1
            text = f"node {node.name} died (exit {code})"
            retry = node.restarts < self.options.max_restarts
            text += f"; restarting it ({node.restarts + 1}/{self.options.max_restarts})" if retry else \
                f"; it was restarted {node.restarts} times already: left stopped"
            _say(text)
            self.status.publish(status_msg(SOURCE, now_s(self.watcher), SolverStatus.ERROR,
                                           error_reason="node_died", message=text))
            node.process = None
            if not retry:
                continue
            node.restarts += 1
            if node.name == "recorder":  # a new bag: the old one keeps what it recorded
                self.bags.append(fresh_bag_path(self.options.bag_path()))
                node.command[node.command.index("--bag") + 1] = str(self.bags[-1])
            if node.name == "contact_sequence" and "--scenario" in node.command:
                # the start plan ran already: admitted again it would restart the walk from its first stance
                at = node.command.index("--scenario")
                del node.command[at:at + 2]
            try:
                self._spawn(node)
                _say(f"node {node.name} restarted")
            except RuntimeError as error:
                _say(str(error))

    def stop(self, drain: IkDrain) -> None:
        """SIGINT the nodes upstream first, the recorder last; SIGKILL what
        still runs at its stage's deadline."""
        deadline = time.monotonic() + STOP_TIMEOUT_S
        stages = (({"contact_sequence"}, 0.2), ({"lpg"}, 0.3), (None, 0.0), ({"ik", "viz", "sim"}, 0.5),
                  ({"recorder"}, 1.0))
        for names, share in stages:
            if names is None:  # the ik answers the reference the lpg published last
                drain.wait(lambda: rclpy.spin_once(self.watcher, timeout_sec=0.02),
                           min(DRAIN_TIMEOUT_S, 0.3 * (deadline - time.monotonic())))
                continue
            running = [n.process for n in self.nodes
                       if n.name in names and n.process is not None and n.process.poll() is None]
            for process in running:
                process.send_signal(signal.SIGINT)
            until = time.monotonic() + share * (deadline - time.monotonic())
            for process in running:
                try:
                    process.wait(timeout=max(0.0, until - time.monotonic()))
                except subprocess.TimeoutExpired:
                    process.kill()
                    process.wait()


class IkDrain:
    """The stamps of the lpg's last reference and the ik's last answer,
    so that a stop lets the ik answer every reference that was published.

    Args:
        node: The rclpy node that subscribes (and is spun by its owner).
    """

    def __init__(self, node: Node) -> None:
        self.last_reference_ns = -1
        self.last_answer_ns = -1
        node.create_subscription(CentroidalState, TOPIC_REFERENCE, self._on_reference, QOS_STREAM)
        node.create_subscription(CentroidalState, TOPIC_IK_STATE, self._on_answer, QOS_STREAM)

    def _on_reference(self, msg: CentroidalState) -> None:
        self.last_reference_ns = max(self.last_reference_ns, _stamp_ns(msg))

    def _on_answer(self, msg: CentroidalState) -> None:
        self.last_answer_ns = max(self.last_answer_ns, _stamp_ns(msg))

    def drained(self) -> bool:
        """The ik has answered the last reference (or none was published)."""
        return self.last_answer_ns >= self.last_reference_ns

    def wait(self, spin: Callable[[], None], timeout_s: float) -> bool:
        """Spin until drained or ``timeout_s`` [s]; returns whether drained."""
        deadline = time.monotonic() + timeout_s
        while not self.drained() and time.monotonic() < deadline:
            spin()
        return self.drained()


def _stamp_ns(msg: CentroidalState) -> int:
    return msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec


def recorder_ready(graph: Node) -> bool:
    """The recorder subscribes to every topic that has a publisher (but
    contact_plan, which it never records), as ``graph``'s view of the DDS graph shows."""
    for topic, _ in graph.get_topic_names_and_types():
        if topic == "/" + TOPIC_PLAN or not graph.get_publishers_info_by_topic(topic):
            continue
        if not any(info.node_name == "recorder" for info in graph.get_subscriptions_info_by_topic(topic)):
            return False
    return True


def _stop_requested() -> threading.Event:
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    return stop


def serve_processes(options: ServeOptions) -> list[Path]:
    """One supervised process per node; returns the bags."""
    default_ros_environment()
    stop = _stop_requested()
    rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    # its node_died statuses are stamped on the suite's clock (the sim's with --sim)
    watcher = rclpy.create_node("serve", parameter_overrides=[Parameter("use_sim_time", value=options.sim)])
    drain = IkDrain(watcher)
    supervisor = Supervisor(options, watcher)
    try:
        supervisor.start()
        while not recorder_ready(watcher) and not stop.is_set():
            rclpy.spin_once(watcher, timeout_sec=0.05)
        _ready(options, supervisor.bags[0])
        while not stop.is_set():
            rclpy.spin_once(watcher, timeout_sec=0.1)
            if not stop.is_set():
                supervisor.check()
    finally:
        supervisor.stop(drain)
        watcher.destroy_node()
        rclpy.try_shutdown()
    return supervisor.bags


def serve_single_process(options: ServeOptions) -> list[Path]:
    """Every node in this process on the wall clock; returns the bag."""
    # heavy (CasADi, Pinocchio, the OCP build), and only this mode needs them here
    from .nodes.contact_planner_node import ContactPlannerNode
    from .nodes.contact_sequence_node import ContactSequenceNode
    from .nodes.ik_node import IkNode
    from .nodes.lpg_node import LpgNode
    from .nodes.recorder_node import RecorderNode
    from .nodes.viz_node import VizNode

    default_ros_environment()
    stop = _stop_requested()
    # a params file applies to every node of this process (rclpy's global arguments)
    rclpy.init(args=["serve", "--ros-args", "--params-file", options.params_file] if options.params_file else None,
               signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)

    def params(**values) -> dict:
        return {"parameter_overrides": [Parameter(k, value=v) for k, v in values.items()]}

    bag = fresh_bag_path(options.bag_path())
    recorder = RecorderNode(**params(bag=str(bag), live_port=options.live_port))
    given = {name: float(getattr(options, name)) for name in ("rate", "horizon") if name in options.given}
    lpg_values = dict(robot=options.robot, compiled=options.compiled, **given)
    if options.control:
        lpg_values["control"] = options.control
    nodes = [recorder, LpgNode(**params(**lpg_values)),
             IkNode(**params(robot=options.robot, **{k: v for k, v in given.items() if k == "rate"})),
             VizNode(**params(robot=options.robot, scenario=options.scenario))]
    watcher = rclpy.create_node("serve")
    drain = IkDrain(watcher)
    executor = MultiThreadedExecutor(num_threads=4)
    for node in [watcher] + nodes:
        executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    try:
        def wait_recorded() -> None:
            while not stop.is_set() and not recorder_ready(recorder):
                recorder.discover()
                time.sleep(0.05)
        wait_recorded()
        # contact_sequence last, once the recorder records everyone else: a plan given at start is recorded
        nodes.append(ContactSequenceNode(**params(robot=options.robot, scenario=options.scenario, start_delay=1.0,
                                                  **{k: v for k, v in given.items() if k == "horizon"})))
        executor.add_node(nodes[-1])
        if options.planner:
            nodes.append(ContactPlannerNode(**params(robot=options.robot)))
            executor.add_node(nodes[-1])
        wait_recorded()
        _ready(options, bag)
        stop.wait()
    finally:
        # upstream first: no new plan, no new reference; then the ik answers the last one
        for node in nodes:
            if isinstance(node, (ContactSequenceNode, LpgNode)):
                executor.remove_node(node)
        drain.wait(lambda: time.sleep(0.02), DRAIN_TIMEOUT_S)
        executor.shutdown(timeout_sec=STOP_TIMEOUT_S / 2)
        recorder.close()
        for node in nodes + [watcher]:
            node.destroy_node()
        rclpy.try_shutdown()
    return [bag]


def _ready(options: ServeOptions, bag: Path) -> None:
    live = f", live view ws://127.0.0.1:{options.live_port}" if options.live_port else ""
    mode = "one process" if options.single_process else "one process per node"
    mode += f", parameters from {options.params_file}" if options.params_file else ""
    _say(f"ready for plans on /{TOPIC_PLAN} (robot {options.robot}, lpg {options.rate:g} Hz, horizon "
         f"{options.horizon:g} s, {options.control or 'config/ocp.yaml control'}, {mode}; bag {bag}{live}); "
         "answers on /lpg/status; Ctrl-C stops")


def parse_args(argv: list[str] | None = None) -> ServeOptions:
    """Options from the command line."""
    parser = argparse.ArgumentParser(prog="python -m centroidal_lpg.serve", description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="talos", help="name in config/robots")
    parser.add_argument("--rate", type=float, help=f"lpg tick rate [Hz] (default: the params file's, else "
                        f"{DEFAULT_RATE:g})")
    parser.add_argument("--horizon", type=float, help=f"receding horizon [s] (default: the params file's, else "
                        f"{DEFAULT_HORIZON:g})")
    parser.add_argument("--params-file", default="", help="ROS parameter YAML for every node (a flag given here "
                        "overrides it)")
    parser.add_argument("--control", choices=("forces", "wrench"), default="",
                        help="OCP formulation (default: config/ocp.yaml's)")
    parser.add_argument("--bag", default="", help="bag folder (default bags/serve_<date>)")
    parser.add_argument("--single-process", action="store_true", help="every node in this process")
    parser.add_argument("--scenario", default="", help="a plan admitted at start (name or YAML path)")
    parser.add_argument("--sim", action="store_true", help="the robot in MuJoCo, closed loop (needs --scenario)")
    parser.add_argument("--live-port", type=int, default=8765, help="Foxglove WebSocket port on 127.0.0.1 (0: off)")
    parser.add_argument("--compiled", action="store_true", help="compiled OCP functions (first run: gcc)")
    parser.add_argument("--max-restarts", type=int, default=3, help="restarts per node before giving up")
    parser.add_argument("--planner", action="store_true", help="the contact_planner node too: a terrain on "
                        "/terrain and a goal on /goal become plans (docs/contact_planning.md)")
    args = parser.parse_args(argv)
    if args.sim and (args.single_process or not args.scenario):
        parser.error("--sim runs one process per node and needs --scenario (where the robot stands)")
    if not 0 <= args.live_port <= 65535:
        parser.error(f"--live-port {args.live_port} is not a port")
    if args.params_file and not Path(args.params_file).is_file():
        parser.error(f"--params-file {args.params_file}: no such file")
    given = frozenset(name for name in ("rate", "horizon") if getattr(args, name) is not None)
    from_file = lpg_parameters_in(Path(args.params_file)) if args.params_file else {}
    rate = args.rate if args.rate is not None else float(from_file.get("rate", DEFAULT_RATE))
    horizon = args.horizon if args.horizon is not None else float(from_file.get("horizon", DEFAULT_HORIZON))
    return ServeOptions(args.robot, rate, horizon, args.control, args.bag, args.single_process,
                        args.scenario, args.sim, args.live_port, args.compiled, args.max_restarts,
                        args.params_file, given, args.planner)


def lpg_parameters_in(path: Path) -> dict:
    """The lpg node's parameters a ROS params file sets (keys ``lpg``, ``/lpg``,
    ``/**/lpg`` or ``/**``, the more specific winning), for the options serve
    itself needs (the sim's lead over the lpg, the ready line)."""
    import yaml

    data = yaml.safe_load(path.read_text()) or {}
    found: dict = {}
    for key in ("/**", "/**/lpg", "lpg", "/lpg"):
        found.update((data.get(key) or {}).get("ros__parameters") or {})
    return found


def main(argv: list[str] | None = None) -> int:
    """Serve until SIGINT / SIGTERM; prints the bag(s)."""
    options = parse_args(argv)
    bags = (serve_single_process if options.single_process else serve_processes)(options)
    for bag in bags:
        _say(f"bag {bag}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
