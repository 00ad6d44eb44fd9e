"""Shared helpers of the ROS pipeline tests (test_msgs_*, test_pipeline_*,
test_recorder_*, test_bad_input*): an isolated DDS domain per test process
and the short plans they run."""

from __future__ import annotations

import os

import pytest

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
rclpy = pytest.importorskip("rclpy", reason="rclpy (ros-jazzy wheels) is not installed")
lpg_msgs = pytest.importorskip("lpg_msgs.msg", reason="lpg_msgs is not built: run make setup")


def domain_id_for(offset: int) -> int:
    """A DDS domain for this test process: 120..214 (no clash with the
    default 0 of other engineers' runs; ports stay below 65535)."""
    return 120 + (os.getpid() * 7 + offset) % 95


SHORT_PLAN = """
name: two_steps
description: TALOS, two short steps, for the pipeline tests.
robot: talos
initial_duration: 0.3
final_duration: 0.4
swing_duration: 0.5
support_duration: 0.2
start:
  left_sole: {xyz: [0.0, 0.085, 0.0]}
  right_sole: {xyz: [0.0, -0.085, 0.0]}
steps:
  - {effector: right_sole, xyz: [0.1, -0.085, 0.0]}
  - {effector: left_sole, xyz: [0.1, 0.085, 0.0]}
"""
