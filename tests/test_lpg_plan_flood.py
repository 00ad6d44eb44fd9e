"""100 contact plans in one second: the lpg takes the newest, keeps its tick
rate (one solve per tick, no backlog of solves) and ``lpg/status`` names the
active plan.

One process per node on the wall clock (contact_sequence, lpg at 10 Hz);
this process publishes the plans on ``contact_plan`` and watches
``lpg/status``.
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from pipeline_fixtures import domain_id_for, lpg_msgs

pytest.importorskip("centroidal_lpg.mpc", reason="the receding-horizon module has not landed")

import rclpy  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402

from centroidal_lpg.nodes.common import QOS_PLAN, QOS_STREAM  # noqa: E402
from centroidal_lpg.nodes.conversions import time_from_msg  # noqa: E402
from centroidal_lpg.nodes.process import stop_processes  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.slow]
RATE = 10.0  # lpg ticks per second
LATENCY_TICKS = 2  # a plan accepted before an lpg tick starts is active at that tick or the next (counted in
# ticks, not seconds: a starved lpg ticks late, and a loaded full suite once took 1.2 s of wall time)
PLANS = 100
FLOOD_S = 1.0
FIRST_ID = 101


def _wait(condition, what: str, timeout_s: float = 60.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.005)


def _plan(plan_id: int, step_x: float, right_x: float = 0.0) -> lpg_msgs.ContactPlan:
    """One step of the right foot from ``right_x`` to ``step_x`` [m], 1.8 s."""
    plan = lpg_msgs.ContactPlan(robot="talos", plan_id=plan_id, initial_duration=0.4, swing_duration=0.6,
                                support_duration=0.2, final_duration=0.6)
    for effector, x, y in (("left_sole", 0.0, 0.085), ("right_sole", right_x, -0.085)):
        patch = lpg_msgs.ContactPatch(effector=effector)
        patch.placement.position.x, patch.placement.position.y = x, y
        patch.placement.orientation.w = 1.0
        plan.start.append(patch)
    step = lpg_msgs.Footstep(effector="right_sole")
    step.placement.position.x, step.placement.position.y = step_x, -0.085
    step.placement.orientation.w = 1.0
    plan.steps.append(step)
    return plan


def test_hundred_plans_in_a_second_the_newest_wins_at_the_tick_rate():
    domain = domain_id_for(66)
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    node = rclpy.create_node("plan_flood", context=context)
    plans = node.create_publisher(lpg_msgs.ContactPlan, "contact_plan", QOS_PLAN)
    statuses: list[tuple[float, lpg_msgs.SolverStatus]] = []  # (time.time() at reception, status)
    node.create_subscription(lpg_msgs.SolverStatus, "lpg/status",
                             lambda m: statuses.append((time.time(), m)), QOS_STREAM)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    python = [sys.executable, "-m"]
    processes = [subprocess.Popen(python + ["centroidal_lpg.nodes.lpg_node", "--rate", str(RATE), "--horizon",
                                            "1.0", "--control", "wrench"], env=env),
                 subprocess.Popen(python + ["centroidal_lpg.nodes.contact_sequence_node"], env=env)]

    def lpg() -> list[lpg_msgs.SolverStatus]:
        return [m for _, m in statuses if m.source == "lpg"]
    try:
        _wait(lambda: plans.get_subscription_count() > 0 and node.count_publishers("/lpg/status") >= 2,
              "the lpg and contact_sequence nodes")
        plans.publish(_plan(1, 0.1))  # the walk running when the flood comes
        # the flood comes once plan 1's step has landed: each plan starts where the robot stands (right foot at
        # 0.1 m), so the bridging rule starts it at once
        _wait(lambda: any(m.active_plan_id == 1 and m.converged and m.plan_time >= 1.05 for m in lpg()),
              "plan 1's step to land")
        flood_start = time.time()
        published: dict[int, float] = {}
        for k in range(PLANS):
            plan_id = FIRST_ID + k
            published[plan_id] = time.time()
            plans.publish(_plan(plan_id, 0.15 + 0.001 * k, right_x=0.1))
            time.sleep(max(0.0, flood_start + (k + 1) * FLOOD_S / PLANS - time.time()))
        flood_end = time.time()
        newest = FIRST_ID + PLANS - 1
        _wait(lambda: any(m.active_plan_id == newest for m in lpg()), "the newest plan to become active", 10.0)
        time.sleep(1.0)
    finally:
        stop_processes(processes)
        executor.shutdown()
        spinner.join(timeout=5)
        node.destroy_node()
        context.try_shutdown()

    assert flood_end - flood_start <= FLOOD_S + 0.1
    accepted = [m.plan_id for _, m in statuses if m.source == "contact_sequence" and m.level == m.OK]
    ticks = [m for m in lpg() if time_from_msg(m.header.stamp) >= flood_start]
    stamps = np.array([time_from_msg(m.header.stamp) for m in ticks])
    active = [m.active_plan_id for m in ticks]
    first_newest = next(m for m in ticks if m.active_plan_id == newest)
    lag_s = time_from_msg(first_newest.header.stamp) - published[newest]
    # when contact_sequence published each plan on contact_sequence (its acceptance's stamp)
    accepted_at = {m.plan_id: time_from_msg(m.header.stamp) for _, m in statuses
                   if m.source == "contact_sequence" and m.level == m.OK}
    window = stamps[stamps <= flood_end + 1.0]
    print(f"{len(published)} plans in {flood_end - flood_start:.2f} s, {len(accepted) - 1} accepted; "
          f"{len(window)} lpg ticks in the {flood_end + 1.0 - flood_start:.2f} s from the first plan on "
          f"({len(set(active))} plans activated), solve median {1e3 * np.median([m.solve_time for m in ticks]):.0f}"
          f" ms, max {1e3 * max(m.solve_time for m in ticks):.0f} ms; the newest active {lag_s:.3f} s after "
          f"it was sent")
    # the newest plan reached the pipeline and is what the lpg runs in the end
    assert accepted[-1] == newest
    assert active[-1] == newest and all(m.active_plan_id == newest for m in ticks
                                        if time_from_msg(m.header.stamp) >= time_from_msg(first_newest.header.stamp))
    # one solve per tick at the tick rate: no backlog (100 plans would be 100 solves)
    expected_ticks = (flood_end + 1.0 - flood_start) * RATE
    assert 0.7 * expected_ticks <= len(window) <= expected_ticks + 2
    assert len(set(active)) <= len(window) and len(set(active)) < PLANS / 4
    after_newest = [m for m in ticks if time_from_msg(m.header.stamp) > accepted_at[newest]]
    assert after_newest.index(first_newest) < LATENCY_TICKS, [m.active_plan_id for m in after_newest[:5]]
    # plans only move forward, each active plan was sent before its tick ended (a tick is stamped when it starts
    # and takes the newest plan when it activates, a few ms later), and the status says which
    assert all(b >= a for a, b in zip(active, active[1:]))
    assert all(m.active_plan_id == m.plan_id for m in ticks)
    for m in ticks:
        if m.active_plan_id >= FIRST_ID:
            assert published[m.active_plan_id] <= time_from_msg(m.header.stamp) + 1.0 / RATE
    # the lpg took the newest plan it had at each tick: no tick ran a plan older than one accepted before the
    # tick LATENCY_TICKS - 1 ticks earlier started
    for earlier, m in zip(ticks, ticks[LATENCY_TICKS - 1:]):
        known = [i for i, t in accepted_at.items() if t < time_from_msg(earlier.header.stamp)]
        if known:
            assert m.active_plan_id >= max(known), (m.active_plan_id, max(known))
    assert sum(m.converged for m in ticks) >= 0.9 * len(ticks)
