"""Soak benchmark of the served suite (issue 18).

    python tests/benchmarks/bench_serve.py [--minutes 30] [--period 4] [--domain-id 57] [-- SERVE ARGS]

Starts ``python -m centroidal_lpg.serve`` (every node, one supervised
process each by default; arguments after ``--`` go to it, e.g. ``--
--single-process --rate 50``), waits for its ``serve: ready for plans``
line, then for ``--minutes``:

* publishes a valid TALOS plan on ``contact_plan`` every ``--period`` [s]
  (stepping in place, or one foot forward and back: each ends where it
  started, so each admits from the stance the previous one left) and a
  bad one half-way between two valid ones (in turn: a NaN position, a
  negative duration, an unknown effector, a foot upside down); every plan
  has its own nonzero ``plan_id``;
* counts the answers of the contact_sequence node on ``lpg/status`` per plan
  (exactly one is expected: accepted, refused with a reason, or superseded),
  the ``node_died`` statuses of serve and its ``serve: node ... died`` lines;
* samples the resident memory of serve and its child processes every 10 s;
* collects the lpg's statuses (header stamps, ``solve_time``).

Then it SIGINTs serve, which must exit within 15 s and print the bags it
closed (a restarted recorder writes a second one), which must exist. It prints a table and writes
tests/benchmarks/results/serve.json (``--out``). Exit status 1 when a plan
got no answer or more than one, a node died, serve did not stop in time or
left no bag, or the memory grew by more than 10 %: the median total RSS of
the last minute over that of the first minute after a 60 s warm-up, minus 1.

DDS: ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` for serve and this process,
``ROS_DOMAIN_ID`` = ``--domain-id``. Serve gets ``--live-port 0`` (no live
view) before the arguments after ``--``, so that a soak never collides with
another serve on the default port; ``-- --live-port 8766`` soaks it too.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Iterable

import numpy as np

REPO = Path(__file__).resolve().parents[2]
RESULTS = Path(__file__).resolve().parent / "results" / "serve.json"
READY = "serve: ready for plans"
DIED = re.compile(r"^serve: node (\S+) died \(exit (-?\d+)\)")
BAG = re.compile(r"^serve: bag (.+)$")
RSS_PERIOD_S = 10.0
WARMUP_S = 60.0
WINDOW_S = 60.0
MAX_RSS_GROWTH = 0.10
STOP_TIMEOUT_S = 15.0
ANSWER_GRACE_S = 15.0
FIRST_PLAN_ID = 10001
FEET = {"left_sole": 0.085, "right_sole": -0.085}  # TALOS stance: y of each sole at x = 0, z = 0 [m]
VALID_KINDS = ("in_place", "forward_back")
BAD_KINDS = ("nan_position", "negative_duration", "unknown_effector", "upside_down")
# compact-form timing of the valid plans [s]: initial, swing, support between the steps, swing, final:
# 0.3 + 0.5 + 0.2 + 0.5 + 0.4 = 1.9 s
TIMING = {"initial_duration": 0.3, "swing_duration": 0.5, "support_duration": 0.2, "final_duration": 0.4}


# ---------------------------------------------------------------- pure parts (tests/test_bench_serve_parts.py)

@dataclass
class AnswerCount:
    """How the contact_sequence node answered the plans sent.

    Attributes:
        answers: plan id -> number of answers received.
        unanswered: Ids of the plans sent that got no answer.
        repeated: Ids of the plans sent that got more than one.
        unexpected: Ids answered that were never sent (another publisher, or an id mangled).
        outcomes: (plan kind, level, error_reason) -> count, over the first answer of each plan.
    """

    answers: dict[int, int]
    unanswered: list[int]
    repeated: list[int]
    unexpected: list[int]
    outcomes: Counter = field(default_factory=Counter)

    @property
    def answered(self) -> int:
        """Plans sent with at least one answer."""
        return sum(1 for n in self.answers.values() if n > 0)


def count_answers(sent: dict[int, str], answers: Iterable[tuple[int, int, str]]) -> AnswerCount:
    """Count the answers per plan.

    Args:
        sent: plan id -> kind of the plan (e.g. ``in_place``, ``nan_position``), every plan sent.
        answers: (plan_id, level, error_reason) of every contact_sequence status, in arrival order.

    Returns:
        The counts; a plan's outcome is that of its first answer.
    """
    counts = dict.fromkeys(sent, 0)
    outcomes: Counter = Counter()
    unexpected: list[int] = []
    for plan_id, level, reason in answers:
        if plan_id not in counts:
            unexpected.append(plan_id)
            continue
        if counts[plan_id] == 0:
            outcomes[(sent[plan_id], level, reason)] += 1
        counts[plan_id] += 1
    return AnswerCount(counts, [i for i, n in counts.items() if n == 0], [i for i, n in counts.items() if n > 1],
                       unexpected, outcomes)


def rss_growth(samples: list[tuple[float, float]], warmup_s: float = WARMUP_S,
               window_s: float = WINDOW_S) -> float | None:
    """Relative growth of the resident memory over the soak.

    Args:
        samples: (time since the suite was ready [s], total RSS [any unit]), in time order.
        warmup_s: Samples before this are ignored [s].
        window_s: Length of the baseline and final windows [s].

    Returns:
        median(RSS of the last ``window_s``) / median(RSS in [warmup_s, warmup_s + window_s)) - 1,
        or None when the samples end before the last sample of the baseline window
        (``warmup_s + window_s - RSS_PERIOD_S``).
    """
    if not samples or samples[-1][0] < warmup_s + window_s - RSS_PERIOD_S:
        return None
    end = samples[-1][0]
    baseline = [rss for t, rss in samples if warmup_s <= t < warmup_s + window_s]
    final = [rss for t, rss in samples if t >= end - window_s and t >= warmup_s]
    if not baseline or not final:
        return None
    return float(np.median(final) / np.median(baseline) - 1.0)


def tick_stats(stamps_s: Iterable[float], solve_times_s: Iterable[float]) -> dict[str, float | None]:
    """Rate and solve times of the lpg ticks.

    Args:
        stamps_s: ``header.stamp`` of every lpg status [s].
        solve_times_s: Their ``solve_time`` [s].

    Returns:
        ``tick_hz`` (ticks per second between the first and last stamp [Hz]),
        ``solve_p50_s``, ``solve_p99_s`` [s]; None where there are too few ticks.
    """
    stamps = np.sort(np.asarray(list(stamps_s), dtype=float))
    solves = np.asarray(list(solve_times_s), dtype=float)
    span = stamps[-1] - stamps[0] if stamps.size >= 2 else 0.0
    return {"tick_hz": float((stamps.size - 1) / span) if span > 0 else None,
            "solve_p50_s": float(np.percentile(solves, 50)) if solves.size else None,
            "solve_p99_s": float(np.percentile(solves, 99)) if solves.size else None}


def failures(answers: AnswerCount, deaths: int, growth: float | None, stop_s: float | None,
             bag_exists: bool) -> list[str]:
    """Why the soak failed (empty: it passed).

    Args:
        answers: The answer counts.
        deaths: Node deaths seen (the larger of the node_died statuses and lines).
        growth: :func:`rss_growth` (None: too short to tell, not a failure).
        stop_s: Time serve took to exit after SIGINT [s] (None: it did not).
        bag_exists: Serve printed at least one bag, and every one it printed exists.
    """
    out = []
    if answers.unanswered:
        out.append(f"{len(answers.unanswered)} plans got no answer (first: {answers.unanswered[:5]})")
    if answers.repeated:
        out.append(f"{len(answers.repeated)} plans got more than one answer (first: {answers.repeated[:5]})")
    if deaths:
        out.append(f"{deaths} node deaths")
    if growth is not None and growth > MAX_RSS_GROWTH:
        out.append(f"RSS grew by {100 * growth:.1f} % (> {100 * MAX_RSS_GROWTH:.0f} %)")
    if stop_s is None or stop_s > STOP_TIMEOUT_S:
        out.append(f"serve did not exit within {STOP_TIMEOUT_S:.0f} s of SIGINT")
    if not bag_exists:
        out.append("serve printed no bag, or one that does not exist")
    return out


def machine_meta(command: list[str]) -> dict:
    """``_meta`` of the result: date [UTC], command line, cores, Python, load average before."""
    return {"date_utc": datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
            "command": " ".join(["python", "tests/benchmarks/bench_serve.py", *command]),
            "cpu_count": os.cpu_count(), "python": platform.python_version(),
            "load_average_before": list(os.getloadavg())}


# ---------------------------------------------------------------- processes and memory

def children(pid: int) -> list[int]:
    """Direct child processes of ``pid`` (from /proc/<pid>/task/*/children)."""
    out: list[int] = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            out += [int(p) for p in (task / "children").read_text().split()]
        except OSError:  # the task ended while we read
            continue
    return out


def rss_kib(pid: int) -> int | None:
    """VmRSS of ``pid`` [KiB], None once it has gone."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except OSError:
        return None
    return None


def process_name(pid: int) -> str:
    """The module of a ``python -m module`` process, else its command name."""
    try:
        argv = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
    except OSError:
        return "?"
    words = [a.decode(errors="replace") for a in argv if a]
    if "-m" in words[:-1]:
        return words[words.index("-m") + 1].rsplit(".", 1)[-1]
    return Path(words[0]).name if words else "?"


def sample_rss(pid: int) -> dict[str, int]:
    """RSS of serve and each direct child [KiB], keyed ``name[pid]``."""
    out = {}
    for p in [pid, *children(pid)]:
        rss = rss_kib(p)
        if rss is not None:
            out[f"{'serve' if p == pid else process_name(p)}[{p}]"] = rss
    return out


class ServeProcess:
    """``python -m centroidal_lpg.serve`` with its stdout read line by line.

    Attributes:
        lines: Every stdout line, with its time.time() [s].
        ready_at: time.time() of the ready line [s], None before it.
        deaths: (node, exit code) of every ``serve: node ... died`` line.
        bags: The paths of the ``serve: bag`` lines (relative ones taken from the repository).
    """

    def __init__(self, args: list[str], env: dict[str, str], log: Path) -> None:
        self._log = log.open("w")
        self.process = subprocess.Popen([sys.executable, "-m", "centroidal_lpg.serve", *args], cwd=REPO, env=env,
                                        stdout=subprocess.PIPE, stderr=self._log, text=True, bufsize=1,
                                        start_new_session=True)
        self.lines: list[tuple[float, str]] = []
        self.ready_at: float | None = None
        self.deaths: list[tuple[str, int]] = []
        self.bags: list[Path] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        for raw in self.process.stdout:
            line = raw.rstrip("\n")
            now = time.time()
            self.lines.append((now, line))
            if line.startswith(READY) and self.ready_at is None:
                self.ready_at = now
            if died := DIED.match(line):
                self.deaths.append((died.group(1), int(died.group(2))))
            if bag := BAG.match(line):
                path = Path(bag.group(1).strip())
                self.bags.append(path if path.is_absolute() else REPO / path)

    def wait_ready(self, timeout_s: float) -> None:
        """Block until the ready line; raise if serve exits or ``timeout_s`` [s] passes."""
        deadline = time.monotonic() + timeout_s
        while self.ready_at is None:
            if self.process.poll() is not None:
                raise RuntimeError(f"serve exited ({self.process.returncode}) before it was ready")
            if time.monotonic() > deadline:
                raise RuntimeError(f"serve printed no '{READY}' line in {timeout_s:.0f} s")
            time.sleep(0.1)

    def stop(self, timeout_s: float) -> float | None:
        """SIGINT serve; the time it took to exit [s], or None if it had to be killed
        (then it and its remaining children are SIGKILLed)."""
        kids = children(self.process.pid)
        begin = time.monotonic()
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
        try:
            self.process.wait(timeout=timeout_s)
            took: float | None = time.monotonic() - begin
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
            for pid in kids:
                try:
                    os.kill(pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
            took = None
        self._reader.join(timeout=5)
        self._log.close()
        return took


# ---------------------------------------------------------------- plans

def _patch(msgs, effector: str, x: float, y: float):
    """A ContactPatch of ``effector`` at (x, y, 0) [m], identity orientation."""
    patch = msgs.ContactPatch(effector=effector)
    patch.placement.position.x, patch.placement.position.y = x, y
    patch.placement.orientation.w = 1.0
    return patch


def _step(msgs, effector: str, x: float, y: float):
    """A Footstep of ``effector`` to (x, y, 0) [m], identity orientation."""
    step = msgs.Footstep(effector=effector)
    step.placement.position.x, step.placement.position.y = x, y
    step.placement.orientation.w = 1.0
    return step


def valid_plan(msgs, plan_id: int, kind: str):
    """A compact-form TALOS plan from the stance ``FEET`` back to it (two steps, 1.9 s).

    ``in_place``: each foot lifted and put down where it was; ``forward_back``:
    the right foot 0.1 m forward, then back.
    """
    plan = msgs.ContactPlan(robot="talos", plan_id=plan_id, **TIMING)
    plan.start = [_patch(msgs, effector, 0.0, y) for effector, y in FEET.items()]
    right, left = FEET["right_sole"], FEET["left_sole"]
    if kind == "in_place":
        plan.steps = [_step(msgs, "right_sole", 0.0, right), _step(msgs, "left_sole", 0.0, left)]
    elif kind == "forward_back":
        plan.steps = [_step(msgs, "right_sole", 0.1, right), _step(msgs, "right_sole", 0.0, right)]
    else:
        raise ValueError(f"unknown valid plan kind {kind!r}")
    return plan


def bad_plan(msgs, plan_id: int, kind: str):
    """An in-place plan broken one way (one of ``BAD_KINDS``), which must be refused."""
    plan = valid_plan(msgs, plan_id, "in_place")
    if kind == "nan_position":
        plan.steps[0].placement.position.x = math.nan
    elif kind == "negative_duration":
        plan.swing_duration = -0.5
    elif kind == "unknown_effector":
        plan.steps[0].effector = "right_hand"
    elif kind == "upside_down":
        plan.steps[0].placement.orientation.x, plan.steps[0].placement.orientation.w = 1.0, 0.0
    else:
        raise ValueError(f"unknown bad plan kind {kind!r}")
    return plan


# ---------------------------------------------------------------- the soak

def parse_args(argv: list[str] | None = None) -> tuple[argparse.Namespace, list[str]]:
    """Bench options, and serve's arguments (everything after ``--``)."""
    argv = sys.argv[1:] if argv is None else argv
    serve_args: list[str] = []
    if "--" in argv:
        cut = argv.index("--")
        argv, serve_args = argv[:cut], argv[cut + 1:]
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     epilog="Arguments after -- go to python -m centroidal_lpg.serve.")
    parser.add_argument("--minutes", type=float, default=30.0, help="soak length [min] (30)")
    parser.add_argument("--period", type=float, default=4.0,
                        help="time between valid plans [s] (4); must exceed a plan (1.9 s) plus serve's start delay")
    parser.add_argument("--domain-id", type=int, default=57, help="ROS_DOMAIN_ID of serve and of this process (57)")
    parser.add_argument("--ready-timeout", type=float, default=300.0,
                        help="longest wait for serve's ready line [s] (300: the first run compiles the OCP)")
    parser.add_argument("--out", type=Path, default=RESULTS, help=f"result JSON ({RESULTS.relative_to(REPO)})")
    parser.add_argument("--log", type=Path, default=None,
                        help="serve's stderr (default: a file in the temporary directory, printed at the end)")
    return parser.parse_args(argv), serve_args


class StatusLog:
    """What arrives on ``lpg/status``, kept small (fields, not messages).

    Attributes:
        answers: (plan_id, level, error_reason, time.time() [s]) of contact_sequence statuses.
        ticks: (header stamp [s], solve_time [s]) of lpg statuses.
        node_died: (time.time() [s], message) of serve's node_died statuses.
    """

    def __init__(self) -> None:
        self.answers: list[tuple[int, int, str, float]] = []
        self.ticks: list[tuple[float, float]] = []
        self.node_died: list[tuple[float, str]] = []

    def __call__(self, msg) -> None:
        now = time.time()
        if msg.source == "contact_sequence":
            self.answers.append((int(msg.plan_id), int(msg.level), msg.error_reason, now))
        elif msg.source == "lpg":
            self.ticks.append((msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec, float(msg.solve_time)))
        elif msg.source == "serve" and msg.error_reason == "node_died":
            self.node_died.append((now, msg.message))


def _wait(condition, what: str, timeout_s: float, serve: ServeProcess) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        if serve.process.poll() is not None:
            raise RuntimeError(f"serve exited ({serve.process.returncode}) while waiting for {what}")
        if time.monotonic() > deadline:
            raise RuntimeError(f"timed out after {timeout_s:.0f} s waiting for {what}")
        time.sleep(0.05)


def soak(args: argparse.Namespace, serve_args: list[str], command: list[str]) -> int:
    """Run the soak (``command``: this script's arguments, for ``_meta``); print
    the table, write the JSON; return the exit status."""
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ["ROS_DOMAIN_ID"] = str(args.domain_id)
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from tqdm import tqdm
    import lpg_msgs.msg as msgs

    from centroidal_lpg.nodes.common import QOS_PLAN, QOS_STREAM, TOPIC_PLAN, TOPIC_STATUS

    meta = machine_meta(command)
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    log = args.log or Path(tempfile.gettempdir()) / f"bench_serve_{os.getpid()}.log"
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=args.domain_id)
    node = rclpy.create_node("bench_serve", context=context)
    statuses = StatusLog()
    node.create_subscription(msgs.SolverStatus, TOPIC_STATUS, statuses, QOS_STREAM)
    plans = node.create_publisher(msgs.ContactPlan, TOPIC_PLAN, QOS_PLAN)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()

    sent: dict[int, str] = {}
    sent_at: dict[int, float] = {}
    rss: list[tuple[float, dict[str, int]]] = []  # (time since ready [s], name[pid] -> RSS [KiB])
    serve = ServeProcess(["--live-port", "0", *serve_args], env, log)
    stop_s: float | None = None
    error: str | None = None
    start: float | None = None  # time.time() of the soak's start and end [s]
    stopped: float | None = None
    try:
        serve.wait_ready(args.ready_timeout)

        def publishers() -> set[str]:
            return {info.node_name for info in node.get_publishers_info_by_topic("/" + TOPIC_STATUS)}
        _wait(lambda: plans.get_subscription_count() > 0 and {"contact_sequence", "lpg"} <= publishers(),
              "contact_sequence and lpg to be discovered", 60.0, serve)
        time.sleep(1.0)  # discovered is not yet matched: the first answer must not be missed
        start = time.time()
        deadline = start + 60.0 * args.minutes
        next_plan, next_rss, k = start, start, 0
        with tqdm(total=round(60 * args.minutes), unit="s", desc="soak", file=sys.stderr) as bar:
            while time.time() < deadline:
                if serve.process.poll() is not None:
                    raise RuntimeError(f"serve exited ({serve.process.returncode}) during the soak")
                now = time.time()
                if now >= next_rss:
                    rss.append((now - serve.ready_at, sample_rss(serve.process.pid)))
                    next_rss += RSS_PERIOD_S
                if now >= next_plan:
                    plan_id = FIRST_PLAN_ID + k
                    if k % 2 == 0:
                        kind = VALID_KINDS[(k // 2) % len(VALID_KINDS)]
                        msg = valid_plan(msgs, plan_id, kind)
                    else:
                        kind = BAD_KINDS[(k // 2) % len(BAD_KINDS)]
                        msg = bad_plan(msgs, plan_id, kind)
                    sent[plan_id], sent_at[plan_id] = kind, time.time()
                    plans.publish(msg)
                    k += 1
                    next_plan += args.period / 2
                    answered = len({a[0] for a in statuses.answers} & sent.keys())
                    bar.set_postfix(sent=len(sent), answered=answered, deaths=len(serve.deaths),
                                    rss_mb=f"{sum(rss[-1][1].values()) / 1024:.0f}" if rss else "-")
                bar.update(max(0, min(bar.total, round(time.time() - start)) - bar.n))
                time.sleep(0.05)
        stopped = time.time()
        _wait(lambda: sent.keys() <= {a[0] for a in statuses.answers}, "the last answers", ANSWER_GRACE_S, serve)
    except RuntimeError as exc:
        error = str(exc)
    except KeyboardInterrupt:
        error = "interrupted"
    finally:
        if start is not None and stopped is None:
            stopped = time.time()
        time.sleep(2.0)  # a late second answer still counts
        stop_s = serve.stop(STOP_TIMEOUT_S)
        executor.shutdown()
        spinner.join(timeout=5)
        node.destroy_node()
        context.try_shutdown()
    meta["load_average_after"] = list(os.getloadavg())
    meta["serve_command"] = " ".join(["python", *serve.process.args[1:]])

    answers = count_answers(sent, [a[:3] for a in statuses.answers])
    totals = [(t, float(sum(sample.values()))) for t, sample in rss]
    growth = rss_growth(totals)
    soaked = [(t, solve) for t, solve in statuses.ticks if start is not None and start <= t <= stopped]
    ticks = tick_stats([t for t, _ in soaked], [solve for _, solve in soaked])
    deaths = max(len(serve.deaths), len(statuses.node_died))
    bag_exists = bool(serve.bags) and all(bag.exists() for bag in serve.bags)
    first_answer = {}
    for plan_id, _, _, t in statuses.answers:
        first_answer.setdefault(plan_id, t)
    latency = [first_answer[i] - sent_at[i] for i in sent if i in first_answer]
    why = failures(answers, deaths, growth, stop_s, bag_exists) + ([error] if error else [])
    result = {
        "minutes": (stopped - start) / 60.0 if start is not None else 0.0, "plans_sent": len(sent), "plans_answered": answers.answered,
        "node_deaths": deaths, "rss_growth": growth, **ticks,
        "plans_unanswered": answers.unanswered, "plans_answered_more_than_once": answers.repeated,
        "answers_for_unsent_plans": answers.unexpected,
        "outcomes": [{"kind": kind, "level": level, "error_reason": reason, "plans": n}
                     for (kind, level, reason), n in sorted(answers.outcomes.items())],
        "answer_latency_p50_s": float(np.median(latency)) if latency else None,
        "answer_latency_max_s": float(max(latency)) if latency else None,
        "lpg_ticks": len(soaked), "node_died_statuses": len(statuses.node_died),
        "node_died_lines": [{"node": name, "exit": code} for name, code in serve.deaths],
        "rss_kib": [{"t_s": round(t, 1), **sample} for t, sample in rss],
        "stop_s": stop_s, "bags": [str(bag) for bag in serve.bags], "bag_exists": bag_exists,
        "serve_log": str(log), "failures": why, "_meta": meta,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print_table(result, rss)
    print(f"wrote {args.out}; serve's stderr: {log}")
    for reason in why:
        print(f"FAILED: {reason}")
    return 1 if why else 0


def print_table(result: dict, rss: list[tuple[float, dict[str, int]]]) -> None:
    """The soak's summary on stdout."""
    def fmt(value, scale: float = 1.0, unit: str = "", digits: int = 1) -> str:
        return "-" if value is None else f"{value * scale:.{digits}f}{unit}"
    rows = [("soak", fmt(result["minutes"], 1, " min")),
            ("plans sent / answered", f"{result['plans_sent']} / {result['plans_answered']}"),
            ("unanswered / answered twice+", f"{len(result['plans_unanswered'])} / "
                                             f"{len(result['plans_answered_more_than_once'])}"),
            ("answer latency median / max", f"{fmt(result['answer_latency_p50_s'], 1e3, ' ms', 0)} / "
                                            f"{fmt(result['answer_latency_max_s'], 1e3, ' ms', 0)}"),
            ("node deaths (lines / statuses)", f"{len(result['node_died_lines'])} / {result['node_died_statuses']}"),
            ("lpg ticks, rate", f"{result['lpg_ticks']}, {fmt(result['tick_hz'], 1, ' Hz')}"),
            ("solve p50 / p99", f"{fmt(result['solve_p50_s'], 1e3, ' ms')} / {fmt(result['solve_p99_s'], 1e3, ' ms')}"),
            ("RSS growth (last min / first min after warm-up)", fmt(result["rss_growth"], 100, " %")),
            ("serve stopped after SIGINT", fmt(result["stop_s"], 1, " s")),
            ("bags", f"{', '.join(result['bags']) or '-'} ({'exist' if result['bag_exists'] else 'MISSING'})")]
    width = max(len(name) for name, _ in rows)
    print()
    for name, value in rows:
        print(f"{name:<{width}}  {value}")
    print("\nanswers (first per plan):")
    for row in result["outcomes"]:
        level = {0: "OK", 1: "WARN", 2: "ERROR"}.get(row["level"], str(row["level"]))
        print(f"  {row['kind']:<18} {level:<5} {row['error_reason']:<20} {row['plans']}")
    if rss:
        first, last = rss[0][1], rss[-1][1]
        print("\nRSS [MiB] at the first and last sample:")
        for name in sorted(first.keys() | last.keys()):
            print(f"  {name:<32} {fmt(first.get(name), 1 / 1024, '', 0):>6} {fmt(last.get(name), 1 / 1024, '', 0):>6}")


def main(argv: list[str] | None = None) -> int:
    """Entry point: parse the options, run the soak."""
    argv = sys.argv[1:] if argv is None else argv
    args, serve_args = parse_args(argv)
    return soak(args, serve_args, argv)


if __name__ == "__main__":
    sys.exit(main())
