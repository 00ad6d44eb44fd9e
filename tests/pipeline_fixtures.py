"""Shared helpers of the ROS pipeline tests (test_msgs_*, test_pipeline_*,
test_recorder_*, test_bad_input*): an isolated DDS domain per test process,
the short plans they run, and :class:`RosGraph` (an rclpy context with its
executor and nodes) behind the ``ros`` fixtures of ``conftest.py``."""

from __future__ import annotations

import os
import signal
import subprocess
import threading
import time
from typing import Any, Callable

import pytest

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
rclpy = pytest.importorskip("rclpy", reason="rclpy (ros-jazzy wheels) is not installed")
lpg_msgs = pytest.importorskip("lpg_msgs.msg", reason="lpg_msgs is not built: run make setup")


def domain_id_for(offset: int) -> int:
    """A DDS domain for this test process: 120..214 (no clash with the
    default 0 of other engineers' runs; ports stay below 65535)."""
    return 120 + (os.getpid() * 7 + offset) % 95


def spin_until(condition: Callable[[], bool], what: str, timeout_s: float = 60.0,
               step: Callable[[], Any] | None = None) -> None:
    """Call ``step`` (default: sleep 10 ms) until ``condition()`` holds.

    Args:
        condition: What to wait for.
        what: Named in the failure message.
        timeout_s: How long to wait [s].
        step: One step of progress, e.g. ``executor.spin_once`` (None: an executor
            spins in another thread, so only time needs to pass).

    Raises:
        AssertionError: ``condition`` did not hold within ``timeout_s``.
    """
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, f"timed out after {timeout_s:g} s waiting for {what}"
        if step is None:
            time.sleep(0.01)
        else:
            step()


def stop_serve(serve: subprocess.Popen, timeout_s: float) -> int:
    """Stop a ``python -m centroidal_lpg.serve`` as Ctrl-C does (SIGINT), wait for it,
    and kill it if it is still running then.

    Args:
        serve: The suite's process.
        timeout_s: How long it may take to stop its nodes and close its bag [s].

    Returns:
        Its exit code.

    Raises:
        subprocess.TimeoutExpired: It did not exit within ``timeout_s`` (then killed).
    """
    serve.send_signal(signal.SIGINT)
    try:
        serve.wait(timeout=timeout_s)
    finally:
        if serve.poll() is None:
            serve.kill()
    return serve.returncode


class RosGraph:
    """An rclpy context on its own DDS domain, one executor, and the nodes to destroy.

    Made by the ``ros`` / ``ros_mt`` fixtures of conftest.py, closed after the test:
    the executor is shut down (its thread joined), every added node destroyed, the
    context shut down.
    """

    def __init__(self, domain_id: int, multithreaded: bool = False) -> None:
        from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor

        self.domain_id = domain_id
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        kind = MultiThreadedExecutor if multithreaded else SingleThreadedExecutor
        self.executor = kind(context=self.context)
        self.nodes: list[Any] = []
        self._thread: threading.Thread | None = None

    def add(self, node: Any) -> Any:
        """Spin ``node`` on the executor and destroy it at the end; returns it."""
        self.executor.add_node(node)
        self.nodes.append(node)
        return node

    def node(self, name: str) -> Any:
        """A plain helper node (subscriptions, publishers of the test), added."""
        return self.add(rclpy.create_node(name, context=self.context))

    def spin_in_background(self) -> None:
        """Spin the executor in a daemon thread until :meth:`close`."""
        self._thread = threading.Thread(target=self.executor.spin, daemon=True)
        self._thread.start()

    def spin_until(self, condition: Callable[[], bool], what: str, timeout_s: float = 60.0) -> None:
        """:func:`spin_until` on this graph: spins the executor itself unless it spins
        in the background already."""
        step = None if self._thread is not None else (lambda: self.executor.spin_once(timeout_sec=0.01))
        spin_until(condition, what, timeout_s, step)

    def close(self) -> None:
        """Stop the executor, destroy the nodes, shut the context down."""
        self.executor.shutdown()
        if self._thread is not None:
            self._thread.join(timeout=5)
        for node in self.nodes:
            node.destroy_node()
        self.context.try_shutdown()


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
