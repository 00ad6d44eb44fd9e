"""Running one node alone in its own process (``--processes`` mode)."""

from __future__ import annotations

import argparse
import signal
import subprocess
import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.parameter import Parameter

from .common import default_ros_environment


def spin_node(node_class: type, ros_args: list[str], parameters: dict) -> int:
    """Init rclpy, spin ``node_class(parameter_overrides=...)`` until SIGINT /
    SIGTERM, then destroy it (the recorder closes its bag there).

    Args:
        node_class: A Node subclass taking ``**node_options``.
        ros_args: Extra command-line arguments for rclpy (``--ros-args ...``).
        parameters: ROS parameters of the node.

    Returns:
        Process exit code.
    """
    default_ros_environment()
    rclpy.init(args=[sys.argv[0], *ros_args])
    node = None
    try:
        # a SIGINT while the node is built (the lpg builds its OCP) stops it cleanly too
        node = node_class(parameter_overrides=[Parameter(k, value=v) for k, v in parameters.items()])
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


def flag_parser(doc: str) -> argparse.ArgumentParser:
    """A node's command line: flags whose absence overrides nothing (see :func:`given`)."""
    return argparse.ArgumentParser(description=doc.splitlines()[0],
                                   epilog="A flag left out keeps the parameter's default (docs/ros_pipeline.md) "
                                          "or its value in a --ros-args --params-file FILE.")


def given(args: argparse.Namespace) -> dict:
    """The flags given on the command line, as parameters: a flag left out
    (None) overrides nothing, so the node's default or a ``--ros-args
    --params-file`` value applies (an override beats the file in rclpy)."""
    return {name: value for name, value in vars(args).items() if value is not None}


def stop_processes(processes: list[subprocess.Popen], timeout_s: float = 10.0) -> None:
    """SIGINT each running process in turn, so that it shuts down cleanly (the
    recorder closes its bag), and SIGKILL one still running after
    ``timeout_s`` [s]."""
    for process in processes:
        if process.poll() is None:
            process.send_signal(signal.SIGINT)
            try:
                process.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                process.kill()
