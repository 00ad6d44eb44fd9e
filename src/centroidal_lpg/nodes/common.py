"""What every node shares: topic names, QoS profiles, the DDS environment,
status messages and time in seconds."""

from __future__ import annotations

import os

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from lpg_msgs.msg import SolverStatus

from ..exceptions import PlanError
from .conversions import time_to_msg

TOPIC_PLAN = "contact_plan"
TOPIC_PLAN_RECEIVED = "contact_plan/received"
TOPIC_SEQUENCE = "contact_sequence"
TOPIC_TRAJECTORY = "centroidal_trajectory"
TOPIC_REFERENCE = "centroidal_reference"
TOPIC_MEASURED = "centroidal_state_measured"
TOPIC_JOINT_TRAJECTORY = "joint_trajectory"
TOPIC_JOINT_STATES = "joint_states"
TOPIC_IK_STATE = "ik/centroidal_state"
TOPIC_IK_LATEST = "ik/latest_state"
"""The IK's newest state, latched: a restarted lpg resumes from it although the IK is idle."""
TOPIC_BASE_POSE = "ik/base_pose"
TOPIC_BASE_TWIST = "ik/base_twist"
TOPIC_BASE_ACCEL = "ik/base_accel"
TOPIC_STATUS = "lpg/status"

QOS_PLAN = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)
"""contact_plan: reliable + volatile, so `ros2 topic pub` (volatile) reaches it; deep, so
that a burst of plans waits in the queue instead of being dropped."""

QOS_LATCHED = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""contact_sequence: the last accepted sequence, delivered to late joiners."""

QOS_STREAM = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
"""Per-tick outputs: reliable, and deep enough that a busy recorder drops nothing."""


def default_ros_environment() -> None:
    """Keep DDS on the loopback unless the user said otherwise (must run
    before ``rclpy.init``; see docs/ros2_from_pypi.md)."""
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")


def now_s(node: Node) -> float:
    """The node's clock (ROS time: sim time when use_sim_time is set) [s]."""
    return node.get_clock().now().nanoseconds * 1e-9


def status_msg(source: str, time_s: float, level: int = SolverStatus.OK, **fields) -> SolverStatus:
    """A SolverStatus stamped ``time_s`` [s] with the given fields."""
    msg = SolverStatus(source=source, level=level, **fields)
    msg.header.stamp = time_to_msg(time_s)
    return msg


def plan_error_status(source: str, time_s: float, error: PlanError, plan_id: int,
                      active_plan_id: int) -> SolverStatus:
    """ERROR status that says which phase, which field and why."""
    return status_msg(source, time_s, SolverStatus.ERROR, plan_id=plan_id, active_plan_id=active_plan_id,
                      error_reason=error.reason, error_phase=-1 if error.phase is None else int(error.phase),
                      error_field=error.field or "", message=str(error))


class CountingPublisher:
    """A publisher that counts what it sends (the stepped runner waits until
    the recorder has received as many messages as were published)."""

    def __init__(self, publisher, counts: dict[str, int]) -> None:
        self._publisher = publisher
        self._counts = counts
        self.topic = publisher.topic_name
        counts.setdefault(self.topic, 0)

    def publish(self, msg) -> None:
        self._publisher.publish(msg)
        self._counts[self.topic] += 1

    def __getattr__(self, name: str):
        return getattr(self._publisher, name)


class CountingNode(Node):
    """A Node whose own publishers count their messages in :attr:`published`
    (fully qualified topic -> count); rclpy's internal ones (parameter
    events, created during ``Node.__init__``) are left alone."""

    def __init__(self, name: str, **node_options) -> None:
        self.published: dict[str, int] | None = None
        super().__init__(name, **node_options)
        self.published = {}

    def create_publisher(self, *args, **kwargs):  # type: ignore[override]
        publisher = super().create_publisher(*args, **kwargs)
        if self.published is None:
            return publisher
        return CountingPublisher(publisher, self.published)
