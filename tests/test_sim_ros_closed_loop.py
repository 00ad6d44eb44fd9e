"""The ROS closed loop, stepped: the lpg node re-plans from the sim node's
``centroidal_state_measured`` at every tick, the sim node tracks the lpg's
``centroidal_trajectory``; a step of flat_walk with a lateral push in single
support ends balanced on the planned footholds."""

from __future__ import annotations

import os
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
pytest.importorskip("lpg_msgs.msg", reason="ros2_ws not built (make setup builds lpg_msgs)")
pytest.importorskip("centroidal_lpg.mpc", reason="the receding-horizon module has not landed")

from pipeline_fixtures import domain_id_for  # noqa: E402

from wb_ik.sim.closed_loop import retimed_scenario, support_margin  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.slow]
RATE = 5.0  # LPG ticks per second (each tick waits for its solve: sim time is stepped)


def _spin_until(executor, condition, timeout_s: float = 30.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, "timed out"
        executor.spin_once(timeout_sec=0.01)


def test_lpg_replans_from_the_simulated_robot():
    from geometry_msgs.msg import WrenchStamped
    from lpg_msgs.msg import ContactSequence as ContactSequenceMsg
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from centroidal_lpg.nodes.common import QOS_LATCHED, QOS_STREAM
    from centroidal_lpg.nodes.conversions import sequence_to_msg, time_from_msg
    from centroidal_lpg.nodes.lpg_node import LpgNode
    from wb_ik.sim.node import SimNode

    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id_for(62))
    sequence = retimed_scenario("flat_walk", 0.25, steps=1)
    try:
        stepped = Parameter("use_timer", value=False)
        sim = SimNode(context=context, parameter_overrides=[stepped])
        lpg = LpgNode(context=context, parameter_overrides=[stepped, Parameter("closed_loop", value=True),
                                                            Parameter("rate", value=RATE),
                                                            Parameter("horizon", value=1.5)])
        probe = rclpy.create_node("probe", context=context)
        sequence_pub = probe.create_publisher(ContactSequenceMsg, "contact_sequence", QOS_LATCHED)
        push_pub = probe.create_publisher(WrenchStamped, "push", QOS_STREAM)
        executor = SingleThreadedExecutor(context=context)
        for node in (sim, lpg, probe):
            executor.add_node(node)
        sequence_pub.publish(sequence_to_msg(sequence, 0.0, "world"))
        _spin_until(executor, lambda: sim.sequence is not None and lpg._pending is not None)
        sim.advance(1e-3)  # a first measurement for the first tick
        push_time = float(sequence.start_times[1]) + 0.3
        pushed = False
        while not lpg.done:
            received = sim.trajectories_received
            report = lpg.tick(sim.time_s)
            assert report.published
            _spin_until(executor, lambda: sim.trajectories_received > received)
            if not pushed and sim.time_s >= push_time:
                push = WrenchStamped()
                push.wrench.force.y = 200.0  # 20 N s over the default 0.1 s
                push_pub.publish(push)
                _spin_until(executor, lambda: sim.pushes_received == 1)
                pushed = True
            measured = sim.advance(1.0 / RATE)
            _spin_until(executor, lambda: lpg._measured is not None
                        and time_from_msg(lpg._measured.header.stamp) >= measured.time - 1e-9)
        final = sim.advance(0.5)
        assert pushed
        assert all(r.ok for r in lpg.reports if r.published), [r for r in lpg.reports if not r.ok]
        feet = sim.simulator.effector_positions()
        for patch in sequence.phases[-1].contacts:
            assert np.linalg.norm(feet[patch.effector][:2] - patch.position_world[:2]) < 0.02
        assert set(final.contact_wrenches) == {"left_sole", "right_sole"}
        points = {name: e.points_in_contact_frame for name, e in sim.robot.config.effectors.items()}
        assert support_margin(final.centroidal.com[:2], sequence, points) > 0.0
        assert np.linalg.norm(final.centroidal.com_velocity) < 0.05
        for node in (sim, lpg, probe):
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
