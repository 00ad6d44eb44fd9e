"""contact_sequence node: takes contact plans (a scenario file at start, or
messages on ``contact_plan``), validates and times them, republishes them on
``contact_sequence`` (reliable, transient_local, depth 1).

Timing rule: an accepted plan starts at ``header.stamp`` of the published
ContactSequence, which is the node's clock when it accepted the plan plus
``start_delay``, or the plan's own ``header.stamp`` when that is later (to
schedule a plan).
The lpg node switches to it at its first tick at or after that stamp.

A rejected plan gets an ERROR on ``lpg/status`` (source ``contact_sequence``,
``error_reason`` / ``error_phase`` / ``error_field``) and in the log; the
active plan stays active.
"""

from __future__ import annotations

import argparse
import sys

from lpg_msgs.msg import ContactPlan, SolverStatus
from lpg_msgs.msg import ContactSequence as ContactSequenceMsg

from ..contacts import ContactSequence, validate_sequence
from ..exceptions import ConfigError, PlanError
from ..robot import load_robot_config
from ..scenario import scenario_data, sequence_from_dict
from .common import (CountingNode, QOS_LATCHED, QOS_PLAN, QOS_STREAM, TOPIC_PLAN, TOPIC_SEQUENCE, TOPIC_STATUS,
                     now_s, plan_error_status, status_msg)
from .conversions import plan_from_msg, sequence_to_msg, time_from_msg

SOURCE = "contact_sequence"


class ContactSequenceNode(CountingNode):
    """Validates contact plans and publishes them as timed sequences.

    Parameters (ROS):
        robot (str): Robot used when a plan leaves ``robot`` empty [talos].
        scenario (str): Scenario name or YAML path published at start ('' = none).
        world_frame (str): ``header.frame_id`` of the sequences [world].
        start_delay (float): Time between accepting a plan and its start [s]
            (0; separate processes use ~1 s so that every node has the plan
            before it starts).
    """

    def __init__(self, **node_options) -> None:
        super().__init__("contact_sequence", **node_options)
        self.robot_name = self.declare_parameter("robot", "talos").value
        self.world_frame = self.declare_parameter("world_frame", "world").value
        scenario = self.declare_parameter("scenario", "").value
        self.start_delay = float(self.declare_parameter("start_delay", 0.0).value)
        self.sequence_publisher = self.create_publisher(ContactSequenceMsg, TOPIC_SEQUENCE, QOS_LATCHED)
        self.status_publisher = self.create_publisher(SolverStatus, TOPIC_STATUS, QOS_STREAM)
        self.create_subscription(ContactPlan, TOPIC_PLAN, self.submit, QOS_PLAN)
        self.active: ContactSequence | None = None
        self.active_start_s = 0.0
        self.accepted = 0
        self.rejected: list[PlanError] = []
        self._next_id = 1
        if scenario:
            self.submit_scenario(scenario)

    def submit_scenario(self, name: str) -> ContactSequence | None:
        """Load a scenario (name or YAML path) and submit it like a received plan."""
        try:
            data = scenario_data(name)
            robot = self._robot(str(data.get("robot", self.robot_name)))
            sequence = sequence_from_dict(data, 0)
            return self._accept(sequence, robot, requested_id=0, not_before_s=0.0)
        except PlanError as error:
            self._reject(error, 0)
            return None

    def submit(self, msg: ContactPlan) -> ContactSequence | None:
        """Validate a ContactPlan message and publish it; None when rejected."""
        try:
            robot = self._robot(msg.robot or self.robot_name)
            sequence = plan_from_msg(msg, robot, 0)
            return self._accept(sequence, robot, int(msg.plan_id), time_from_msg(msg.header.stamp))
        except PlanError as error:
            self._reject(error, int(msg.plan_id))
            return None

    def _robot(self, name: str):
        try:
            return load_robot_config(name)
        except ConfigError as error:
            raise PlanError("unknown_robot", str(error), field="robot") from None

    def _accept(self, sequence: ContactSequence, robot, requested_id: int,
                not_before_s: float) -> ContactSequence:
        sequence = validate_sequence(sequence, tuple(robot.effectors), robot.reach, robot.default_friction)
        plan_id = requested_id or self._next_id
        self._next_id = max(self._next_id, plan_id) + 1
        sequence = ContactSequence(sequence.robot, sequence.phases, plan_id)
        start_s = max(now_s(self) + self.start_delay, not_before_s)
        self.sequence_publisher.publish(sequence_to_msg(sequence, start_s, self.world_frame))
        self.active, self.active_start_s = sequence, start_s
        self.accepted += 1
        text = (f"accepted plan {plan_id}: {sequence.robot}, {len(sequence.phases)} phases, "
                f"{sequence.duration:.3f} s, starts at t = {start_s:.3f} s")
        self.get_logger().info(text)
        self.status_publisher.publish(status_msg(SOURCE, now_s(self), SolverStatus.OK, plan_id=plan_id,
                                                 active_plan_id=plan_id, plan_duration=sequence.duration,
                                                 converged=True, message=text))
        return sequence

    def _reject(self, error: PlanError, plan_id: int) -> None:
        self.rejected.append(error)
        active_id = self.active.plan_id if self.active is not None else 0
        self.get_logger().error(f"rejected plan: {error}")
        self.status_publisher.publish(plan_error_status(SOURCE, now_s(self), error, plan_id, active_id))


def main(argv: list[str] | None = None) -> int:
    """Run the node alone: ``python -m centroidal_lpg.nodes.contact_sequence_node``."""
    from .process import spin_node

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="talos")
    parser.add_argument("--scenario", default="")
    parser.add_argument("--start-delay", type=float, default=0.0, help="[s]")
    args, ros_args = parser.parse_known_args(argv)
    return spin_node(ContactSequenceNode, ros_args,
                     {"robot": args.robot, "scenario": args.scenario, "start_delay": args.start_delay})


if __name__ == "__main__":
    sys.exit(main())
