"""``make serve SIM=1 SCENARIO=flat_walk`` as a user runs it: the suite with
TALOS in MuJoCo in closed loop, started as a process. The scenario's walk
completes standing, a plan published by the user while the robot stands
then runs in closed loop too, and after SIGINT an independent reader (the
``mcap`` library and its ROS 2 decoder) finds in the bag that the measured
CoM height never fell more than ``MAX_DROP_M`` below the lpg's reference,
that both plans reached their end, that the robot stands where the second
plan ends, and that no node reported a fall. Mid-walk the lpg process is
stopped (SIGSTOP) for ``STALL_S`` of wall time, the way a loaded machine
starves it: the physics waits for it instead of walking on an old horizon.

No timing luck: the suite follows the sim's ``/clock`` (a loaded machine
makes the run slower, not different), every wait is on a property with a
generous timeout, and nothing asserts a duration.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from pipeline_fixtures import domain_id_for, lpg_msgs, stop_serve

import rclpy  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402

from centroidal_lpg.nodes.common import QOS_PLAN, QOS_STREAM  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.slow]
RATE = 20.0
START_S = 600.0  # a machine's first --compiled start runs gcc; a loaded CI machine is slow
RUN_S = 300.0  # longest wall time of one plan (the physics runs at ~0.3-0.6 x real time on 2 loaded cores)
MAX_DROP_M = 0.05
"""Largest drop of the measured CoM height below the reference's [m]."""
SETTLE_S = 0.5
"""Simulated time after the second plan's end that the bag must hold [s]."""
STALL_S = 3.0
"""Wall time for which the lpg process is stopped mid-walk [s] (less than the sim's planner_wait, 5 s)."""


def _wait(condition, what: str, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.05)


def _placement(target, x: float, y: float) -> None:
    target.placement.position.x, target.placement.position.y = x, y
    target.placement.orientation.w = 1.0


def two_more_steps(plan_id: int) -> lpg_msgs.ContactPlan:
    """From flat_walk's last stance (feet at x 0.6 m), the right foot, then the left, 0.15 m ahead."""
    plan = lpg_msgs.ContactPlan(robot="talos", plan_id=plan_id, initial_duration=0.6, swing_duration=0.8,
                                support_duration=0.25, final_duration=0.8)
    for name, y in (("left_sole", 0.085), ("right_sole", -0.085)):
        patch = lpg_msgs.ContactPatch(effector=name)
        _placement(patch, 0.6, y)
        plan.start.append(patch)
    for name, y in (("right_sole", -0.085), ("left_sole", 0.085)):
        step = lpg_msgs.Footstep(effector=name)
        _placement(step, 0.75, y)
        plan.steps.append(step)
    return plan


def lpg_pid(serve_pid: int) -> int:
    """The pid of serve's lpg node process."""
    for task in Path(f"/proc/{serve_pid}/task").iterdir():
        for child in (task / "children").read_text().split():
            if b"lpg_node" in Path(f"/proc/{child}/cmdline").read_bytes():
                return int(child)
    raise AssertionError("serve runs no lpg node")


def _stamp(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def test_serve_sim_walks_standing_and_runs_a_users_plan(tmp_path):
    domain = domain_id_for(81)
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    serve = subprocess.Popen([sys.executable, "-m", "centroidal_lpg.serve", "--sim", "--scenario", "flat_walk",
                              "--compiled", "--rate", str(RATE), "--live-port", "0", "--bag", str(tmp_path / "bag")],
                             env=env, stdout=subprocess.PIPE, text=True)
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(line.rstrip() for line in serve.stdout), daemon=True)
    reader.start()
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    user = rclpy.create_node("user", context=context)
    statuses: list = []
    measured: list = []
    user.create_subscription(lpg_msgs.SolverStatus, "lpg/status", statuses.append, QOS_STREAM)
    user.create_subscription(lpg_msgs.CentroidalState, "centroidal_state_measured", measured.append, QOS_STREAM)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(user)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()

    def ended(plan_id: int):
        """The lpg's status of the plan's last tick, or None."""
        return next((s for s in list(statuses) if s.source == "lpg" and s.plan_id == plan_id
                     and s.plan_time + 1 / RATE > s.plan_duration), None)

    try:
        _wait(lambda: any("serve: ready for plans" in line for line in lines) or serve.poll() is not None,
              "the ready line", START_S)
        assert serve.poll() is None, "\n".join(lines[-30:])
        # the lpg starved mid-walk, in the second step (plan time 2-4 s)
        _wait(lambda: any(s.source == "lpg" and s.plan_id == 1 and s.plan_time > 2.0 for s in list(statuses)),
              "flat_walk's second step", RUN_S)
        pid = lpg_pid(serve.pid)
        os.kill(pid, signal.SIGSTOP)
        try:
            time.sleep(STALL_S)
        finally:
            os.kill(pid, signal.SIGCONT)
        _wait(lambda: ended(1), "the end of flat_walk", RUN_S)
        # the user's plan, while the robot stands at flat_walk's end
        plans = user.create_publisher(lpg_msgs.ContactPlan, "contact_plan", QOS_PLAN)
        _wait(lambda: plans.get_subscription_count() >= 1, "contact_plan's subscriber", 60)
        plans.publish(two_more_steps(2))
        _wait(lambda: any(s.source == "contact_sequence" and s.plan_id == 2 for s in list(statuses)),
              "the answer to the user's plan", 60)
        answer = next(s for s in statuses if s.source == "contact_sequence" and s.plan_id == 2)
        assert answer.error_reason == "accepted", answer.message
        _wait(lambda: ended(2), "the end of the user's plan", RUN_S)
        end_s = _stamp(ended(2))  # on the suite's clock, the sim's
        _wait(lambda: measured and _stamp(measured[-1]) > end_s + SETTLE_S, "the robot at rest after the plan",
              RUN_S)
    finally:
        try:
            stop_serve(serve, 30)
        finally:
            executor.shutdown()
            spinner.join(timeout=5)
            user.destroy_node()
            context.try_shutdown()
    reader.join(timeout=5)
    assert serve.returncode == 0
    assert not [line for line in lines if "died" in line]
    bags = [Path(m.group(1)) for line in lines if (m := re.match(r"serve: bag (.*)", line))]
    assert len(bags) == 1 and (bags[0] / "metadata.yaml").is_file()

    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    sequences, references, coms, falls = {}, [], [], []
    for path in sorted(bags[0].glob("*.mcap")):
        with open(path, "rb") as stream:
            for _, channel, _, msg in make_reader(stream, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
                    topics=["/contact_sequence", "/centroidal_reference", "/centroidal_state_measured",
                            "/lpg/status"]):
                if channel.topic == "/contact_sequence":
                    sequences[msg.plan_id] = (_stamp(msg), sum(p.duration for p in msg.phases))
                elif channel.topic == "/centroidal_reference":
                    references.append((_stamp(msg), msg.plan_id, msg.com.x, msg.com.y, msg.com.z))
                elif channel.topic == "/centroidal_state_measured":
                    coms.append((_stamp(msg), msg.com.x, msg.com.y, msg.com.z))
                elif msg.error_reason == "fell":
                    falls.append(msg.message)
    assert not falls, falls
    assert sorted(sequences) == [1, 2]
    references.sort()
    ref = np.array(references)
    com = np.array(sorted(coms))
    # both plans ran to their end, each from its start, in closed loop
    for plan_id, (start_s, duration_s) in sequences.items():
        times = ref[ref[:, 1] == plan_id, 0] - start_s
        assert len(times) > 0.5 * RATE * duration_s, f"plan {plan_id}: {len(times)} references"
        assert times.min() < 0.5 and times.max() > duration_s - 1.5 / RATE, (plan_id, times.min(), times.max())
    # the measured CoM height never fell below the plan's by more than MAX_DROP_M, from the first reference to
    # the end of the bag (after a plan the reference holds its last value)
    after = com[com[:, 0] >= ref[0, 0]]
    planned_z = np.interp(after[:, 0], ref[:, 0], ref[:, 4])
    drop = planned_z - after[:, 3]
    assert drop.max() < MAX_DROP_M, f"CoM {drop.max():.3f} m below the plan at t = {after[drop.argmax(), 0]:.2f} s"
    # standing where the user's plan ends: at its final reference, at rest
    start_2, duration_2 = sequences[2]
    assert com[-1, 0] > start_2 + duration_2 + SETTLE_S - 0.05
    final = ref[-1, 2:5]
    assert np.linalg.norm(com[-1, 1:4] - final) < 0.03, (com[-1, 1:4], final)
    assert final[0] > 0.65  # two steps beyond flat_walk's end (x 0.56 m)
