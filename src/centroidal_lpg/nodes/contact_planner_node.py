"""contact_planner node: ``terrain`` (latched) and ``goal`` (PoseStamped, world) in, a ContactPlan on
``contact_plan`` out, planned by :mod:`contact_planner` from the last stance of the newest ``contact_sequence``
(the standing start before any); a new goal, or a new terrain once a goal is set, plans again. Each terrain
and goal gets one answer on ``lpg/status`` (source ``contact_planner``): ERROR with ``error_reason`` /
``error_field`` (a refused terrain keeps the previous one) or OK."""

from __future__ import annotations

import sys

from geometry_msgs.msg import PoseStamped
from lpg_msgs.msg import ContactPlan, ContactSequence as ContactSequenceMsg, SolverStatus, Terrain
from rclpy.node import Node

from contact_planner import PlanningError, RobotReach, SurfacePlanner, TerrainError
from contact_planner.planner import yaw_of
from contact_planner.scenarios import standing_start

from ..contacts import rotation_from_quaternion
from ..robot import load_robot_config
from .common import QOS_LATCHED, QOS_PLAN, QOS_STREAM, TOPIC_PLAN, TOPIC_SEQUENCE, TOPIC_STATUS, now_s, status_msg
from .conversions import sequence_from_msg, time_to_msg, xyz_of
from .parameters import contact_planner_specs, declare, planner_settings
from .terrain_conversions import plan_to_msg, terrain_from_msg

SOURCE = "contact_planner"


class ContactPlannerNode(Node):
    """Plans contact sequences from a terrain and a goal (parameters: :func:`.parameters.contact_planner_specs`)."""

    def __init__(self, **node_options) -> None:
        super().__init__("contact_planner", **node_options)
        values = declare(self, contact_planner_specs())
        self.frame, self.robot = str(values["world_frame"]), load_robot_config(str(values["robot"]))
        self.planner = SurfacePlanner(self.robot, RobotReach.load(self.robot.name, mass=float(values["reach_mass"])),
                                      planner_settings(values))
        self.terrain, self.goal, self.stance = None, None, standing_start(self.robot.name)  # until a sequence
        self.plan_publisher = self.create_publisher(ContactPlan, TOPIC_PLAN, QOS_PLAN)
        self.status_publisher = self.create_publisher(SolverStatus, TOPIC_STATUS, QOS_STREAM)
        self.create_subscription(Terrain, "terrain", self._on_terrain, QOS_LATCHED)
        self.create_subscription(PoseStamped, "goal", self._on_goal, QOS_PLAN)
        self.create_subscription(ContactSequenceMsg, TOPIC_SEQUENCE, self._on_sequence, QOS_LATCHED)

    def _status(self, level: int, reason: str, text: str, field: str = "") -> None:
        if level == SolverStatus.ERROR:  # one severity per logging call site (rclpy)
            self.get_logger().error(text)
        else:
            self.get_logger().info(text)
        self.status_publisher.publish(status_msg(SOURCE, now_s(self), level, error_reason=reason, error_field=field,
                                                 message=text))

    def _on_sequence(self, msg: ContactSequenceMsg) -> None:
        self.stance = sequence_from_msg(msg)[0].phases[-1].contacts  # where the robot will stand

    def _frame_ok(self, frame_id: str, what: str) -> bool:
        if frame_id not in ("", self.frame):
            self._status(SolverStatus.ERROR, "bad_frame", f"{what} in {frame_id}, not {self.frame}", "header.frame_id")
        return frame_id in ("", self.frame)

    def _on_terrain(self, msg: Terrain) -> None:
        if self._frame_ok(msg.header.frame_id, "terrain"):
            try:
                self.terrain = terrain_from_msg(msg, tuple(self.robot.effectors))
            except TerrainError as error:
                return self._status(SolverStatus.ERROR, error.what, f"refused terrain: {error}", error.where)
            self._status(SolverStatus.OK, "terrain", f"terrain of {len(self.terrain.surfaces)} surfaces")
            if self.goal is not None:  # a new terrain replaces the plan
                self.plan()

    def _on_goal(self, msg: PoseStamped) -> None:
        if self._frame_ok(msg.header.frame_id, "goal"):
            q = msg.pose.orientation
            self.goal = (xyz_of(msg.pose.position)[:2], yaw_of(rotation_from_quaternion(q.x, q.y, q.z, q.w)))
            self.plan()

    def plan(self) -> None:
        """Plan towards the goal on the terrain, publish the plan and answer on the status."""
        try:
            if self.terrain is None:
                raise PlanningError("no_terrain", "a goal but no terrain yet (publish one on terrain)")
            result = self.planner.plan(self.terrain, self.stance, *self.goal)
        except PlanningError as error:
            return self._status(SolverStatus.ERROR, error.reason, f"no plan: {error}", error.effector)
        self.plan_publisher.publish(plan_to_msg(result, self.frame, time_to_msg(now_s(self))))
        (x, y), steps, ms = self.goal[0], len(result.steps), result.solve_s * 1e3
        self._status(SolverStatus.OK, "planned", f"planned {steps} steps to ({x:.3f}, {y:.3f}) m in {ms:.0f} ms")


def main(argv: list[str] | None = None) -> int:
    """Run the node alone: ``python -m centroidal_lpg.nodes.contact_planner_node``."""
    from .process import flag_parser, given, spin_node
    parser = flag_parser(__doc__)
    parser.add_argument("--robot")
    args, ros_args = parser.parse_known_args(argv)
    return spin_node(ContactPlannerNode, ros_args, given(args))


if __name__ == "__main__":
    sys.exit(main())
