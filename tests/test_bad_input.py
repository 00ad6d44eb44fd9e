"""Malformed plans, and plans a running suite must not take, published on
contact_plan get exactly one specific ERROR on lpg/status (reason, phase,
field), the node survives, the running plan stays active, the next valid
plan is accepted and keeps its place in the id sequence."""

from __future__ import annotations

import math

import pytest

from pipeline_fixtures import lpg_msgs

from centroidal_lpg.nodes.common import QOS_LATCHED, QOS_PLAN, QOS_STREAM
from centroidal_lpg.nodes.contact_sequence_node import ContactSequenceNode

pytestmark = pytest.mark.ros


def patch(effector: str, x: float, y: float) -> lpg_msgs.ContactPatch:
    msg = lpg_msgs.ContactPatch(effector=effector)
    msg.placement.position.x, msg.placement.position.y = x, y
    return msg


def valid_plan(right_x: float = 0.0) -> lpg_msgs.ContactPlan:
    """Double support, right foot swings 0.1 m forward from ``right_x``, double support."""
    both = [patch("left_sole", 0.0, 0.085), patch("right_sole", right_x, -0.085)]
    moved = [patch("left_sole", 0.0, 0.085), patch("right_sole", right_x + 0.1, -0.085)]
    return lpg_msgs.ContactPlan(robot="talos", phases=[
        lpg_msgs.ContactPhase(duration=0.5, contacts=both),
        lpg_msgs.ContactPhase(duration=0.6, contacts=[patch("left_sole", 0.0, 0.085)]),
        lpg_msgs.ContactPhase(duration=0.5, contacts=moved)])


def _compact(start: list[lpg_msgs.ContactPatch]) -> lpg_msgs.ContactPlan:
    return lpg_msgs.ContactPlan(start=start, steps=[lpg_msgs.Footstep(effector="right_sole")])


def _switching(phases: int) -> list[lpg_msgs.ContactPhase]:
    """0.1 s phases, the right foot lifting and landing in place."""
    both = [patch("left_sole", 0.1, 0.085), patch("right_sole", 0.1, -0.085)]
    return [lpg_msgs.ContactPhase(duration=0.1, contacts=both if k % 2 == 0 else both[:1]) for k in range(phases)]


def bad_plans() -> list[tuple[str, lpg_msgs.ContactPlan, tuple[str, int, str]]]:
    """(name, plan, expected (error_reason, error_phase, error_field)); each
    plan is refused while the first valid plan runs (it ends with the right
    foot at x = 0.1 m)."""
    cases = []

    def case(name, expected, edit):
        plan = valid_plan(0.1)
        edited = edit(plan)
        plan = edited if isinstance(edited, lpg_msgs.ContactPlan) else plan
        cases.append((name, plan, expected))

    case("empty plan", ("empty_plan", -1, ""), lambda p: lpg_msgs.ContactPlan())
    case("NaN position", ("non_finite", 1, "contacts[0].placement.position"),
         lambda p: setattr(p.phases[1].contacts[0].placement.position, "x", math.nan))
    case("inf duration", ("non_finite", 0, "duration"), lambda p: setattr(p.phases[0], "duration", math.inf))
    case("NaN friction", ("non_finite", 2, "contacts[1].friction_coefficient"),
         lambda p: setattr(p.phases[2].contacts[1], "friction_coefficient", math.nan))
    case("NaN quaternion", ("non_finite", 0, "contacts[0].placement.orientation"),
         lambda p: setattr(p.phases[0].contacts[0].placement.orientation, "z", math.nan))
    case("zero duration", ("bad_duration", 2, "duration"), lambda p: setattr(p.phases[2], "duration", 0.0))
    case("negative duration", ("bad_duration", 1, "duration"), lambda p: setattr(p.phases[1], "duration", -0.3))
    case("unknown effector", ("unknown_effector", 2, "contacts[1].effector"),
         lambda p: setattr(p.phases[2].contacts[1], "effector", "right_hand"))
    case("non-unit quaternion", ("bad_quaternion", 2, "contacts[1].placement.orientation"),
         lambda p: setattr(p.phases[2].contacts[1].placement.orientation, "w", 1.2))
    case("unreachable step", ("unreachable", 2, "contacts[1].placement.position"),
         lambda p: setattr(p.phases[2].contacts[1].placement.position, "y", -2.5))
    case("unreachable contacts", ("unreachable", 0, "contacts"),
         lambda p: p.phases[0].contacts.append(patch("left_gripper", 0.0, 2.5)))
    case("no contact in a phase", ("no_contact", 1, "contacts"), lambda p: setattr(p.phases[1], "contacts", []))
    case("thousands of phases", ("too_many_phases", -1, "phases"),
         lambda p: setattr(p, "phases", [lpg_msgs.ContactPhase(duration=0.1, contacts=p.phases[0].contacts)
                                         for _ in range(5000)]))
    case("a message of megabytes", ("message_too_large", -1, ""),
         lambda p: setattr(p, "phases", [lpg_msgs.ContactPhase(duration=0.1, contacts=p.phases[0].contacts * 8)
                                         for _ in range(2000)]))
    case("thousands of steps", ("too_many_phases", -1, "steps"),
         lambda p: lpg_msgs.ContactPlan(start=p.phases[0].contacts,
                                        steps=[lpg_msgs.Footstep(effector="right_sole")] * 600))
    case("17 contacts in a phase", ("too_many_contacts", 0, "contacts"),
         lambda p: setattr(p.phases[0], "contacts", p.phases[0].contacts * 9))
    case("unknown robot", ("unknown_robot", -1, "robot"), lambda p: setattr(p, "robot", "hrp2"))
    case("a robot name of 300 characters", ("string_too_long", -1, "robot"), lambda p: setattr(p, "robot", "r" * 300))
    case("a relative path as robot", ("unknown_robot", -1, "robot"), lambda p: setattr(p, "robot", "../robots/talos"))
    case("an absolute path as robot", ("unknown_robot", -1, "robot"),
         lambda p: setattr(p, "robot", "/etc/hostname"))
    case("another robot than the running one", ("wrong_robot", -1, "robot"), lambda p: setattr(p, "robot", "solo12"))
    case("an effector name of 300 characters", ("string_too_long", 1, "contacts[0].effector"),
         lambda p: setattr(p.phases[1].contacts[0], "effector", "e" * 300))
    case("a frame other than world", ("bad_frame", -1, "header.frame_id"),
         lambda p: setattr(p.header, "frame_id", "map"))
    case("compact form without start", ("bad_field", -1, "start"),
         lambda p: lpg_msgs.ContactPlan(steps=[lpg_msgs.Footstep(effector="left_sole")]))
    case("duplicate effector in the compact start", ("duplicate_effector", -1, "start[1].effector"),
         lambda p: _compact([patch("left_sole", 0.0, 0.085), patch("left_sole", 0.0, 0.085)]))
    case("duplicate effector in a phase", ("duplicate_effector", 2, "contacts[1].effector"),
         lambda p: setattr(p.phases[2].contacts[1], "effector", "left_sole"))
    case("friction 1e9", ("bad_friction", 1, "contacts[0].friction_coefficient"),
         lambda p: setattr(p.phases[1].contacts[0], "friction_coefficient", 1e9))
    case("friction 0.001", ("bad_friction", 0, "contacts[1].friction_coefficient"),
         lambda p: setattr(p.phases[0].contacts[1], "friction_coefficient", 0.001))
    case("a 1e-9 s swing", ("short_duration", 1, "duration"), lambda p: setattr(p.phases[1], "duration", 1e-9))
    case("3 x 1e308 s", ("bad_duration", -1, "duration"),
         lambda p: [setattr(phase, "duration", 1e308) for phase in p.phases])
    case("a foot upside down", ("bad_normal", 2, "contacts[0].placement.orientation"),
         lambda p: (setattr(p.phases[2].contacts[0].placement.orientation, "x", 1.0),
                    setattr(p.phases[2].contacts[0].placement.orientation, "w", 0.0)))
    case("more switches than the horizon's intervals", ("too_many_switches", -1, "phases"),
         lambda p: setattr(p, "phases", _switching(40)))
    case("first phase 0.6 m off the robot", ("stance_mismatch", 0, "contacts[1].placement"),
         lambda p: setattr(p.phases[0].contacts[1].placement.position, "x", 0.7))
    case("the whole plan 50 m away", ("stance_mismatch", 0, "contacts[0].placement"),
         lambda p: [setattr(c.placement.position, "x", c.placement.position.x + 50.0)
                    for phase in p.phases for c in phase.contacts])
    case("a first phase the robot never stands in", ("stance_mismatch", 0, "contacts"),
         lambda p: setattr(p, "phases", p.phases[1:]))
    case("an id already accepted", ("duplicate_plan_id", -1, "plan_id"), lambda p: setattr(p, "plan_id", 1))
    return cases


def test_each_bad_plan_gets_its_error_and_the_next_valid_plan_is_accepted(ros_mt):
    node = ros_mt.add(ContactSequenceNode(context=ros_mt.context))
    user = ros_mt.node("user")
    statuses: list = []
    sequences: list = []
    user.create_subscription(lpg_msgs.SolverStatus, "lpg/status", statuses.append, QOS_STREAM)
    user.create_subscription(lpg_msgs.ContactSequence, "contact_sequence", sequences.append, QOS_LATCHED)
    publisher = user.create_publisher(lpg_msgs.ContactPlan, "contact_plan", QOS_PLAN)
    ros_mt.spin_in_background()
    wait = ros_mt.spin_until

    wait(lambda: publisher.get_subscription_count() > 0 and node.status_publisher.get_subscription_count() > 0,
         "discovery")
    publisher.publish(valid_plan())
    wait(lambda: len(sequences) == 1 and len(statuses) == 1, "the first plan's sequence and answer")
    assert sequences[0].plan_id == 1 and statuses[-1].level == lpg_msgs.SolverStatus.OK
    for name, plan, (reason, phase, field) in bad_plans():
        before = len(statuses)
        publisher.publish(plan)
        wait(lambda: len(statuses) > before, f"the answer to {name}")
        status = statuses[-1]
        assert status.source == "contact_sequence", name
        assert status.level == lpg_msgs.SolverStatus.ERROR, name
        assert (status.error_reason, status.error_phase, status.error_field) == (reason, phase, field), name
        assert status.active_plan_id == 1, name  # the accepted plan stays active
        assert reason in status.message and status.message, name
    assert len(sequences) == 1  # nothing rejected was published
    before = len(statuses)
    publisher.publish(valid_plan(0.1))
    wait(lambda: len(sequences) == 2 and len(statuses) > before, "the next valid plan")
    assert sequences[1].plan_id == 2 and statuses[-1].level == lpg_msgs.SolverStatus.OK
    assert statuses[-1].error_reason == "accepted"
    assert len(node.rejected) == len(bad_plans())
    assert len(statuses) == len(bad_plans()) + 2  # one answer per plan
