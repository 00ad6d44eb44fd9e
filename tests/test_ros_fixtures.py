"""The ROS fixtures of conftest.py: a DDS domain no other test process holds, a graph
that spins until a condition holds, and the markers of the fast lane."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from pipeline_fixtures import spin_until

TESTS = Path(__file__).resolve().parent


def test_another_process_gets_another_domain(ros_domain_id):
    code = ("import sys; sys.path.insert(0, %r); import conftest; "
            "print(conftest._lock_domain(wait_s=0.0)[0])" % str(TESTS))
    other = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    assert 215 <= ros_domain_id <= 232
    assert int(other.stdout.split()[-1]) != ros_domain_id


def test_a_message_goes_round_on_the_graph(ros):
    from std_msgs.msg import String

    from centroidal_lpg.nodes.common import QOS_STREAM

    node = ros.node("talker")
    heard: list[str] = []
    node.create_subscription(String, "chatter", lambda msg: heard.append(msg.data), QOS_STREAM)
    publisher = node.create_publisher(String, "chatter", QOS_STREAM)
    assert ros.context.get_domain_id() == ros.domain_id
    ros.spin_until(lambda: publisher.get_subscription_count() == 1, "discovery", 30.0)
    publisher.publish(String(data="hello"))
    ros.spin_until(lambda: heard == ["hello"], "the message", 30.0)


def test_spin_until_names_what_it_waited_for():
    steps: list[int] = []
    with pytest.raises(AssertionError, match="waiting for the impossible"):
        spin_until(lambda: False, "the impossible", 0.05, step=lambda: steps.append(1))
    assert steps  # it kept stepping until the deadline
    counted: list[int] = []
    spin_until(lambda: len(counted) > 3, "a few steps", 5.0, step=lambda: counted.append(1))
    assert len(counted) == 4  # and stops stepping once the condition holds


def test_the_fast_lane_takes_the_unit_tests_only():
    # make test-quick's selection: this module imports pipeline_fixtures (ros), the
    # architecture tests do not (unit), test_ik's slow ones are left out.
    collected = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "--collect-only", "-m", "unit",
         str(TESTS / "test_ros_fixtures.py"), str(TESTS / "test_architecture.py"), str(TESTS / "test_ik.py")],
        capture_output=True, text=True, timeout=300, cwd=TESTS.parent).stdout
    selected = [line for line in collected.splitlines() if "::" in line]
    assert any(line.startswith("tests/test_architecture.py::") for line in selected)
    assert not any(line.startswith("tests/test_ros_fixtures.py::") for line in selected)
    assert any(line.startswith("tests/test_ik.py::") for line in selected)
    assert "tests/test_ik.py::test_report_flags_torques_and_limit_violations" not in selected
