"""`python -m centroidal_lpg.publish_plan <file.yaml>` reaches a running
contact_sequence node and prints its verdict (exit 0 accepted, 1 rejected)."""

from __future__ import annotations

import os
import subprocess
import sys
import threading

import pytest

from pipeline_fixtures import SHORT_PLAN, domain_id_for, lpg_msgs  # noqa: F401

import rclpy
from rclpy.executors import MultiThreadedExecutor

from centroidal_lpg.nodes.contact_sequence_node import ContactSequenceNode

pytestmark = pytest.mark.ros


def test_publish_plan_command_gets_the_nodes_answer(tmp_path):
    domain = domain_id_for(8)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    node = ContactSequenceNode(context=context)
    executor = MultiThreadedExecutor(context=context)
    executor.add_node(node)
    thread = threading.Thread(target=executor.spin, daemon=True)
    thread.start()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    good = tmp_path / "good.yaml"
    good.write_text(SHORT_PLAN)
    bad = tmp_path / "bad.yaml"
    bad.write_text(SHORT_PLAN.replace("swing_duration: 0.5", "swing_duration: -0.5"))
    try:
        ok = subprocess.run([sys.executable, "-m", "centroidal_lpg.publish_plan", str(good), "--plan-id", "7"],
                            env=env, capture_output=True, text=True, timeout=60)
        assert ok.returncode == 0, ok.stderr
        assert "accepted plan 7" in ok.stdout
        rejected = subprocess.run([sys.executable, "-m", "centroidal_lpg.publish_plan", str(bad)],
                                  env=env, capture_output=True, text=True, timeout=60)
        assert rejected.returncode == 1
        assert "[bad_duration] phase 1, duration" in rejected.stdout
        assert node.active is not None and node.active.plan_id == 7  # still the good plan
    finally:
        executor.shutdown()
        thread.join(timeout=5)
        node.destroy_node()
        context.try_shutdown()
