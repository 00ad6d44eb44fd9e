"""The contact_planner node in-process (issue 22): a terrain and a goal in, a plan that
contact_sequence accepts out; bad terrain and a goal in another frame get one ERROR each."""

from __future__ import annotations

from pathlib import Path

import pytest
from geometry_msgs.msg import PoseStamped

from pipeline_fixtures import RosGraph, lpg_msgs

from centroidal_lpg.contacts import validate_sequence
from centroidal_lpg.nodes.common import QOS_LATCHED, QOS_PLAN, QOS_STREAM, TOPIC_PLAN, TOPIC_STATUS
from centroidal_lpg.nodes.contact_planner_node import ContactPlannerNode
from centroidal_lpg.nodes.contact_sequence_node import ContactSequenceNode
from centroidal_lpg.nodes.conversions import plan_from_msg
from centroidal_lpg.nodes.terrain_conversions import terrain_from_msg, terrain_to_msg
from centroidal_lpg.robot import load_robot_config
from contact_planner.scenarios import stairs_goal, stairs_terrain

@pytest.fixture
def graph(ros: RosGraph) -> RosGraph:
    """conftest's graph, on a DDS domain no other test process holds."""
    return ros


def _wire(graph: RosGraph, with_sequence: bool = False):
    planner = graph.add(ContactPlannerNode(context=graph.context))
    sequencer = graph.add(ContactSequenceNode(context=graph.context)) if with_sequence else None
    helper = graph.node("contact_planner_test")
    plans, statuses = [], []
    helper.create_subscription(lpg_msgs.ContactPlan, TOPIC_PLAN, plans.append, QOS_PLAN)
    helper.create_subscription(lpg_msgs.SolverStatus, TOPIC_STATUS, statuses.append, QOS_STREAM)
    terrain = helper.create_publisher(lpg_msgs.Terrain, "terrain", QOS_LATCHED)
    goal = helper.create_publisher(PoseStamped, "goal", QOS_PLAN)
    graph.spin_until(lambda: planner.count_subscribers(TOPIC_STATUS) >= 1
                     and helper.count_subscribers("goal") >= 1 and helper.count_publishers(TOPIC_PLAN) >= 1,
                     "discovery", 30.0)
    return planner, sequencer, plans, statuses, terrain, goal


def _goal(x: float, y: float, frame: str = "world") -> PoseStamped:
    msg = PoseStamped()
    msg.header.frame_id = frame
    msg.pose.position.x, msg.pose.position.y, msg.pose.orientation.w = x, y, 1.0
    return msg


def _mine(statuses):
    return [s for s in statuses if s.source == "contact_planner"]


def test_terrain_and_goal_give_a_plan_contact_sequence_accepts(graph):
    planner, sequencer, plans, statuses, terrain, goal = _wire(graph, with_sequence=True)
    terrain.publish(terrain_to_msg(stairs_terrain(rise=0.15)))
    graph.spin_until(lambda: any(s.error_reason == "terrain" for s in _mine(statuses)), "terrain answer")
    goal.publish(_goal(*stairs_goal()))
    graph.spin_until(lambda: plans and sequencer.accepted >= 1, "a plan, accepted")
    answers = _mine(statuses)
    assert [s.error_reason for s in answers] == ["terrain", "planned"]
    assert answers[-1].level == lpg_msgs.SolverStatus.OK
    robot = load_robot_config("talos")
    sequence = validate_sequence(plan_from_msg(plans[0], robot, 1), tuple(robot.effectors), robot.reach,
                                 robot.default_friction)
    final = sequence.phases[-1].contacts
    assert {p.effector for p in final} == {"left_sole", "right_sole"}
    assert all(abs(p.position_world[2] - 0.9) < 1e-6 for p in final)  # on the top of six 15 cm stairs
    assert abs(sum(p.position_world[0] for p in final) / 2 - stairs_goal()[0]) <= 0.1 + 1e-9
    assert plans[0].header.frame_id == "world" and len(plans[0].steps) >= 12


def test_bad_terrain_and_a_foreign_goal_get_one_error_each(graph):
    planner, _, plans, statuses, terrain, goal = _wire(graph)
    good = terrain_to_msg(stairs_terrain())
    bad = terrain_to_msg(stairs_terrain())
    corners = bad.surfaces[2].vertices
    dent = corners[1]  # moved inside the triangle of the other three: the polygon turns back there
    dent.x = (corners[0].x + corners[2].x + corners[3].x) / 3
    dent.y = (corners[0].y + corners[2].y + corners[3].y) / 3
    terrain.publish(bad)
    graph.spin_until(lambda: _mine(statuses), "the refusal")
    goal.publish(_goal(*stairs_goal()))  # no valid terrain yet
    graph.spin_until(lambda: len(_mine(statuses)) >= 2, "no terrain")
    goal.publish(_goal(1.0, 0.0, frame="map"))
    graph.spin_until(lambda: len(_mine(statuses)) >= 3, "the frame refusal")
    refused, no_terrain, frame = _mine(statuses)[:3]
    assert refused.level == lpg_msgs.SolverStatus.ERROR and refused.error_reason == "non_convex"
    assert refused.error_field.startswith("surfaces[2].vertices") and "refused terrain" in refused.message
    assert (no_terrain.error_reason, frame.error_reason, frame.error_field) == ("no_terrain", "bad_frame",
                                                                                 "header.frame_id")
    assert planner.terrain is None and not plans
    terrain.publish(good)  # a valid terrain with the goal set: planned at once
    graph.spin_until(lambda: plans and len(_mine(statuses)) >= 5, "a plan after the good terrain")
    assert [s.error_reason for s in _mine(statuses)[3:]] == ["terrain", "planned"]
    assert len(terrain_from_msg(good).surfaces) == 7


def test_serve_runs_the_planner_only_when_asked(tmp_path):
    from centroidal_lpg.serve import node_processes, parse_args

    plain = [node.name for node in node_processes(parse_args([]), tmp_path / "bag")]
    processes = node_processes(parse_args(["--planner"]), tmp_path / "bag")
    assert "contact_planner" not in plain
    assert [node.name for node in processes] == plain + ["contact_planner"]
    planner = processes[-1]
    assert planner.ready_topic == "/contact_plan"
    assert planner.command[2:5] == ["centroidal_lpg.nodes.contact_planner_node", "--robot", "talos"]


DOC = Path(__file__).resolve().parents[1] / "docs" / "contact_planning.md"


def test_the_docs_ros2_topic_pub_lines_plan_up_the_stairs():
    import re

    import yaml

    from centroidal_lpg.nodes.conversions import message_from_dict, xyz_of
    from contact_planner import RobotReach, SurfacePlanner
    from contact_planner.scenarios import standing_start

    text = DOC.read_text()
    terrain_line = re.search(r'^ros2 topic pub --once --qos-reliability reliable --qos-durability transient_local '
                             r'terrain lpg_msgs/msg/Terrain "(.*)"$', text, re.M)
    goal_line = re.search(r'^ros2 topic pub --once goal geometry_msgs/msg/PoseStamped "(.*)"$', text, re.M)
    terrain = terrain_from_msg(message_from_dict(lpg_msgs.Terrain, yaml.safe_load(terrain_line.group(1))),
                               tuple(load_robot_config("talos").effectors))
    goal = message_from_dict(PoseStamped, yaml.safe_load(goal_line.group(1)))
    assert goal.header.frame_id == "world" and len(terrain.surfaces) == 4
    plan = SurfacePlanner(load_robot_config("talos"), RobotReach.load("talos")).plan(
        terrain, standing_start(), xyz_of(goal.pose.position)[:2])
    final = plan.to_sequence().phases[-1].contacts
    assert all(abs(p.position_world[2] - 0.3) < 1e-6 for p in final)  # both feet on the third stair
