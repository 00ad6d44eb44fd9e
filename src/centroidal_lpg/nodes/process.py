"""Running one node alone in its own process (``--processes`` mode)."""

from __future__ import annotations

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
    node = node_class(parameter_overrides=[Parameter(k, value=v) for k, v in parameters.items()])
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0
