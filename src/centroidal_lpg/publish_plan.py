"""Publish a contact plan from a scenario YAML file (``ros2`` is not installable here):

    python -m centroidal_lpg.publish_plan config/scenarios/flat_walk.yaml [--plan-id 0] [--timeout 10]

The YAML is the scenario format (:mod:`centroidal_lpg.scenario`): the
compact form (``start`` + ``steps``) becomes the ContactPlan's compact form,
the explicit form (``phases``) its ``phases``. The plan goes out on
``contact_plan`` (reliable, volatile) once a subscriber is matched; the
command then prints the contact_sequence node's verdict from ``lpg/status``
(accepted, or the error with phase and field) and exits 0 / 1.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from lpg_msgs.msg import ContactPatch, ContactPhase, ContactPlan, Footstep, SolverStatus

from .contacts import quaternion_from_rotation, rotation_from_rpy
from .nodes.common import QOS_PLAN, QOS_STREAM, TOPIC_PLAN, TOPIC_STATUS, default_ros_environment
from .scenario import scenario_path


def _placement(target, data: dict[str, Any]) -> None:
    target.placement.position.x, target.placement.position.y, target.placement.position.z = \
        (float(v) for v in data.get("xyz", [0.0, 0.0, 0.0]))
    if "quaternion" in data:
        quat = [float(v) for v in data["quaternion"]]  # kept as given: the node checks the norm
    else:
        quat = quaternion_from_rotation(rotation_from_rpy(*np.asarray(data.get("rpy", [0, 0, 0]), dtype=float)))
    orientation = target.placement.orientation
    orientation.x, orientation.y, orientation.z, orientation.w = (float(v) for v in quat)
    target.friction_coefficient = float(data.get("mu", 0.0))


def _patch(effector: str, data: dict[str, Any]) -> ContactPatch:
    patch = ContactPatch(effector=effector)
    _placement(patch, data)
    return patch


def plan_msg_from_dict(data: dict[str, Any], plan_id: int = 0) -> ContactPlan:
    """ContactPlan of a scenario dict (values are not validated here: the
    contact_sequence node does it and reports errors)."""
    msg = ContactPlan(robot=str(data.get("robot", "")), plan_id=int(plan_id))
    if "phases" in data:
        for phase in data["phases"]:
            msg.phases.append(ContactPhase(duration=float(phase.get("duration", 0.0)), contacts=[
                _patch(name, placement) for name, placement in (phase.get("contacts") or {}).items()]))
        return msg
    for key in ("initial_duration", "swing_duration", "support_duration", "final_duration"):
        if key in data:
            setattr(msg, key, float(data[key]))
    msg.start = [_patch(name, placement) for name, placement in (data.get("start") or {}).items()]
    for step in data.get("steps", []):
        footstep = Footstep(effector=str(step["effector"]), release=bool(step.get("break", False)),
                            swing_duration=float(step.get("swing_duration", 0.0)),
                            support_duration=float(step.get("support_duration", 0.0)))
        if not footstep.release:
            _placement(footstep, step)
        msg.steps.append(footstep)
    return msg


def publish(msg: ContactPlan, timeout_s: float = 10.0) -> SolverStatus | None:
    """Publish ``msg`` on contact_plan; return the contact_sequence node's status about it."""
    import rclpy

    default_ros_environment()
    rclpy.init()
    node = rclpy.create_node("publish_plan")
    replies: list[SolverStatus] = []
    node.create_subscription(SolverStatus, TOPIC_STATUS,
                             lambda s: replies.append(s) if s.source == "contact_sequence" else None, QOS_STREAM)
    publisher = node.create_publisher(ContactPlan, TOPIC_PLAN, QOS_PLAN)
    deadline = time.monotonic() + timeout_s
    try:
        while publisher.get_subscription_count() == 0 or node.count_publishers(TOPIC_STATUS) == 0:
            if time.monotonic() > deadline:
                return None
            rclpy.spin_once(node, timeout_sec=0.05)
        time.sleep(0.2)  # let the status subscription match too
        publisher.publish(msg)
        while not replies and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
        return replies[-1] if replies else None
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m centroidal_lpg.publish_plan",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("plan", help="scenario YAML path or name in config/scenarios")
    parser.add_argument("--plan-id", type=int, default=0, help="0 = the node assigns one")
    parser.add_argument("--timeout", type=float, default=10.0, help="[s]")
    args = parser.parse_args(argv)
    path = scenario_path(args.plan)
    if not Path(path).is_file():
        print(f"no such plan file: {path}", file=sys.stderr)
        return 2
    status = publish(plan_msg_from_dict(yaml.safe_load(Path(path).read_text()), args.plan_id), args.timeout)
    if status is None:
        print("no contact_sequence node answered (is the pipeline running?)", file=sys.stderr)
        return 1
    print(status.message)
    return 0 if status.level != SolverStatus.ERROR else 1


if __name__ == "__main__":
    sys.exit(main())
