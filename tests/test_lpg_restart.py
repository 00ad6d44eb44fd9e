"""Fault: the lpg process is killed (SIGKILL) mid-walk and started again.

One process per node, wall clock, open loop (contact_sequence, lpg, ik): the
restarted lpg gets the running plan from ``contact_sequence`` (transient
local, held by the live contact_sequence process) and resumes it from the
robot's state (the IK's, which held during the outage) at the robot's plan
time, later by the outage, never jumping ahead; the IK follows the resumed
timeline and is within 1 cm of the reference 1 s after the restart, and the
walk completes at rest over its last support.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from pipeline_fixtures import domain_id_for, lpg_msgs  # noqa: F401

pytest.importorskip("centroidal_lpg.mpc", reason="the receding-horizon module has not landed")

import rclpy  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402

from centroidal_lpg.nodes.common import QOS_LATCHED, QOS_STREAM  # noqa: E402
from centroidal_lpg.nodes.conversions import sequence_from_msg, time_from_msg, xyz_of  # noqa: E402
from centroidal_lpg.nodes.process import stop_processes  # noqa: E402
from centroidal_lpg.robot import CONFIG_DIR, load_robot  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.slow]
RATE = 10.0  # lpg ticks per second of wall time
KILL_AT = 0.8  # plan time of the kill [s]: the first single support (0.6-1.4 s)


def _wait(condition, what: str, timeout_s: float = 60.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.01)


def _lpg(env: dict) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "centroidal_lpg.nodes.lpg_node", "--rate", str(RATE),
                             "--horizon", "2.0", "--control", "wrench"], env=env)


def _long_walk(folder: Path) -> Path:
    """The flat walk with twice its steps (10.6 s): a restart slowed by a loaded
    machine (up to 6 s seen) still lands mid-walk, with time left to converge."""
    scenario = yaml.safe_load((CONFIG_DIR / "scenarios" / "flat_walk.yaml").read_text())
    steps = scenario["steps"][:-1]
    scenario["steps"] = steps + [{**step, "xyz": [step["xyz"][0] + 0.6, *step["xyz"][1:]]} for step in steps] + [
        {"effector": "right_sole", "xyz": [1.2, -0.085, 0.0]}]
    scenario["terrain"] = [{"xyz": [0.6, 0.0, -0.025], "size": [2.0, 1.0, 0.05]}]
    path = folder / "long_walk.yaml"
    path.write_text(yaml.safe_dump(scenario))
    return path


def test_killed_lpg_restarts_and_the_walk_completes(tmp_path):
    domain = domain_id_for(63)
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    watcher = rclpy.create_node("restart_watcher", context=context)
    references: list[tuple[float, object]] = []  # (wall time received, message)
    statuses: list[tuple[float, object]] = []
    ik_states: list = []
    sequences: list = []
    watcher.create_subscription(lpg_msgs.CentroidalState, "centroidal_reference",
                                lambda m: references.append((time.monotonic(), m)), QOS_STREAM)
    watcher.create_subscription(lpg_msgs.SolverStatus, "lpg/status",
                                lambda m: statuses.append((time.monotonic(), m)), QOS_STREAM)
    watcher.create_subscription(lpg_msgs.CentroidalState, "ik/centroidal_state", ik_states.append, QOS_STREAM)
    watcher.create_subscription(lpg_msgs.ContactSequence, "contact_sequence", sequences.append, QOS_LATCHED)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(watcher)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    processes: list[subprocess.Popen] = []
    try:
        first = _lpg(env)
        processes.append(first)
        processes.append(subprocess.Popen([sys.executable, "-m", "centroidal_lpg.nodes.ik_node", "--rate",
                                           str(RATE)], env=env))
        _wait(lambda: watcher.count_publishers("/centroidal_reference") == 1
              and watcher.count_publishers("/ik/centroidal_state") == 1, "the lpg and ik nodes")
        processes.append(subprocess.Popen([sys.executable, "-m", "centroidal_lpg.nodes.contact_sequence_node",
                                           "--scenario", str(_long_walk(tmp_path)), "--start-delay", "3.0"], env=env))
        # (3 s: the first lpg ticks when the walk starts even on a loaded machine; a fresh lpg whose first tick
        # is late waits for a robot state, then starts from rest at the current plan time)
        _wait(lambda: sequences, "the contact sequence")
        sequence, start_s = sequence_from_msg(sequences[0])

        def plan_time(msg) -> float:  # by the clock, as sent
            return time_from_msg(msg.header.stamp) - start_s
        _wait(lambda: references and references[-1][1].plan_time >= KILL_AT, "the walk to reach the kill time")
        first.send_signal(signal.SIGKILL)
        first.wait(timeout=10)
        killed_at, killed_at_ros = time.monotonic(), time.time()  # the nodes' ROS clock is the system clock
        before = len(references)
        last_before = references[-1][1]
        processes.append(_lpg(env))
        _wait(lambda: len(references) > before, "the restarted lpg's first reference")
        _wait(lambda: any(s.source == "lpg" and s.plan_time + 1.0 / RATE > s.plan_duration + 1e-9
                          for _, s in statuses[-3:]), "the end of the walk", timeout_s=sequence.duration + 30)
        time.sleep(0.5)  # the IK's last outputs
        for process in processes:
            assert process.poll() is None or process is first, "a node process died"
    finally:
        stop_processes(processes[::-1])
        executor.shutdown()
        spinner.join(timeout=5)
        watcher.destroy_node()
        context.try_shutdown()

    after = [m for _, m in references[before:]]
    resumed = plan_time(after[0])
    # A subscriber may miss the restarted node's very first outputs (sent
    # before discovery matched it): its first tick is the earliest stamp
    # after the kill that anyone received (the IK stamps its outputs with the
    # reference's stamp).
    first_tick = min(time_from_msg(m.header.stamp) for m in after + ik_states
                     if time_from_msg(m.header.stamp) > time_from_msg(last_before.header.stamp))
    recovery_s = first_tick - killed_at_ros
    print(f"restart: first new reference {recovery_s:.2f} s after the SIGKILL at plan time "
          f"{last_before.plan_time:.2f} s; resumed at plan time {after[0].plan_time:.2f} s, "
          f"{resumed - after[0].plan_time:.2f} s later than sent)")
    assert {m.plan_id for m in after} == {sequence.plan_id}
    assert resumed > plan_time(last_before)
    assert recovery_s < 30.0
    # The restarted node resumes where the robot is: the IK's last state before it, at its plan time
    # (the clock's plan time is seconds ahead: the feet would have to be where they have never been)
    ik_before = [m for m in ik_states if time_from_msg(m.header.stamp) <= time_from_msg(last_before.header.stamp)]
    assert np.linalg.norm(xyz_of(after[0].com) - xyz_of(ik_before[-1].com)) < 0.01
    assert abs(after[0].plan_time - ik_before[-1].plan_time) < 1e-6, (after[0].plan_time, ik_before[-1].plan_time)
    assert all(b.plan_time > a.plan_time for a, b in zip(after, after[1:]))
    # and every output says so: stamp minus plan_time is the resumed start, later by the outage
    resumed_start = time_from_msg(after[0].header.stamp) - after[0].plan_time
    assert resumed_start > start_s + 1.0
    assert all(abs(time_from_msg(m.header.stamp) - m.plan_time - resumed_start) < 1e-6 for m in after)
    robot = load_robot("talos")
    # the ticks' statuses (WARNs say a missed rate or the wait for the robot's state)
    lpg_after = [s for received, s in statuses if received > killed_at and s.source == "lpg" and s.level != s.WARN]
    assert lpg_after and all(s.active_plan_id == sequence.plan_id for s in lpg_after)
    assert sum(s.converged for s in lpg_after) >= 0.9 * len(lpg_after)
    # the walk completes: the last reference rests over the final support
    final = after[-1]
    assert final.plan_time + 1.0 / RATE > sequence.duration - 1e-9
    assert np.linalg.norm(xyz_of(final.com_velocity)) < 0.02
    sole = robot.config.effectors["left_sole"].points_in_contact_frame  # both soles: the same rectangle
    corners = np.concatenate([sole @ c.rotation_world.T + c.position_world for c in sequence.phases[-1].contacts])
    # the last support: two parallel soles, so its hull is the corners' bounding box
    assert np.all(xyz_of(final.com)[:2] > corners[:, :2].min(axis=0))
    assert np.all(xyz_of(final.com)[:2] < corners[:, :2].max(axis=0))
    # the IK never stopped: it tracked the references after the restart, without errors
    ik_by_stamp = {time_from_msg(m.header.stamp): m for m in ik_states}
    tracked = [(ik_by_stamp[time_from_msg(r.header.stamp)], r) for r in after
               if time_from_msg(r.header.stamp) in ik_by_stamp]
    assert len(tracked) >= 0.8 * len(after)  # all but 2 idle; a loaded IK node skips a few (42 of 49 seen)
    # the IK may miss a step on the jump to the resumed plan (a QP at its iteration cap, seen once in CI), not later
    ik_errors = [s.plan_time for _, s in statuses if s.source == "ik" and s.level == lpg_msgs.SolverStatus.ERROR]
    assert len(ik_errors) <= 2 and all(t < after[len(after) // 2].plan_time for t in ik_errors), ik_errors
    errors = np.array([np.linalg.norm(xyz_of(i.com) - xyz_of(r.com)) for i, r in tracked])
    print(f"IK CoM error after the restart [mm]: {np.round(errors * 1e3, 1).tolist()}")
    # back within 1 cm of the reference within 1 s of the restart, and at the end
    stamps = np.array([time_from_msg(r.header.stamp) for _, r in tracked])
    assert np.any((errors < 0.01) & (stamps <= first_tick + 1.0))
    assert errors[-1] < 0.005
