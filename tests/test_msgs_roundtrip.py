"""lpg_msgs: rclpy CDR -> rosbags decode, and message <-> dataclass round trips."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline_fixtures import lpg_msgs  # noqa: F401  (skips without the built package)

from rclpy.serialization import serialize_message
from rosbags.typesys import get_types_from_msg

from centroidal_lpg.bag.definitions import ensure_type, find_msg_file, jazzy_typestore
from centroidal_lpg.contacts import ContactPatch, ContactPhase, ContactSequence, rotation_from_rpy
from centroidal_lpg.exceptions import PlanError
from centroidal_lpg.nodes import conversions as cv
from centroidal_lpg.robot import load_robot_config
from centroidal_lpg.trajectory import CentroidalTrajectory

MSG_NAMES = ["ContactPatch", "ContactPhase", "Footstep", "ContactPlan", "ContactSequence", "ContactPointForce",
             "ContactForce", "CentroidalState", "CentroidalTrajectory", "SolverStatus"]


def random_sequence(rng: np.random.Generator, phases: int = 4) -> ContactSequence:
    out = []
    for _ in range(phases):
        contacts = tuple(ContactPatch(name, rng.uniform(-1, 1, 3), rotation_from_rpy(*rng.uniform(-0.5, 0.5, 3)),
                                      float(rng.uniform(0.1, 1.0)))
                         for name in rng.permutation(["left_sole", "right_sole", "left_gripper"])[:2])
        out.append(ContactPhase(float(rng.uniform(0.1, 2.0)), contacts))
    return ContactSequence("talos", tuple(out), int(rng.integers(1, 1000)))


@pytest.fixture(scope="module")
def typestore():
    store = jazzy_typestore()
    for name in MSG_NAMES:
        ensure_type(store, f"lpg_msgs/msg/{name}")
    return store


def test_every_message_file_is_found_and_parses():
    for name in MSG_NAMES:
        path = find_msg_file(f"lpg_msgs/msg/{name}")
        assert path is not None, name
        assert f"lpg_msgs/msg/{name}" in get_types_from_msg(path.read_text(), f"lpg_msgs/msg/{name}")


def test_rclpy_cdr_decodes_with_rosbags(typestore):
    rng = np.random.default_rng(3)
    for _ in range(5):
        sequence = random_sequence(rng)
        msg = cv.sequence_to_msg(sequence, float(rng.uniform(0, 1e5)), "world")
        decoded = typestore.deserialize_cdr(serialize_message(msg), "lpg_msgs/msg/ContactSequence")
        assert decoded.plan_id == sequence.plan_id
        assert decoded.header.stamp.sec == msg.header.stamp.sec
        assert decoded.header.stamp.nanosec == msg.header.stamp.nanosec
        for phase_msg, phase in zip(decoded.phases, sequence.phases):
            assert phase_msg.duration == phase.duration
            for c_msg, c in zip(phase_msg.contacts, phase.contacts):
                assert c_msg.effector == c.effector
                assert np.allclose([c_msg.placement.position.x, c_msg.placement.position.y,
                                    c_msg.placement.position.z], c.position_world, atol=0, rtol=0)
        status = cv_status(rng)
        back = typestore.deserialize_cdr(serialize_message(status), "lpg_msgs/msg/SolverStatus")
        for field in ("plan_id", "active_plan_id", "level", "source", "error_reason", "error_phase",
                      "error_field", "solve_time", "plan_time", "message"):
            assert getattr(back, field) == getattr(status, field), field
        plan = cv.plan_msg_from_sequence(sequence)
        plan.steps = [lpg_msgs.Footstep(effector="left_sole", release=True)]
        back = typestore.deserialize_cdr(serialize_message(plan), "lpg_msgs/msg/ContactPlan")
        assert back.steps[0].release and back.swing_duration == plan.swing_duration


def cv_status(rng):
    msg = lpg_msgs.SolverStatus(plan_id=int(rng.integers(1, 99)), active_plan_id=int(rng.integers(1, 99)), level=2,
                                source="lpg", solve_time=float(rng.uniform()), plan_time=float(rng.uniform()),
                                error_reason="x", error_phase=int(rng.integers(-1, 9)), error_field="f",
                                message="m")
    return msg


def test_sequence_message_round_trip():
    rng = np.random.default_rng(0)
    for _ in range(10):
        sequence = random_sequence(rng)
        start = float(rng.uniform(0, 1e6))
        back, back_start = cv.sequence_from_msg(cv.sequence_to_msg(sequence, start, "world"))
        assert back.plan_id == sequence.plan_id and back.robot == sequence.robot
        assert abs(back_start - start) < 1e-9 * max(1.0, start)
        for a, b in zip(back.phases, sequence.phases):
            assert a.duration == b.duration and a.effectors == b.effectors
            for pa, pb in zip(a.contacts, b.contacts):
                assert np.allclose(pa.position_world, pb.position_world, atol=1e-12)
                assert np.allclose(pa.rotation_world, pb.rotation_world, atol=1e-9)
                assert pa.friction_coefficient == pb.friction_coefficient


def test_trajectory_message_round_trip_keeps_forces_and_contact_points():
    rng = np.random.default_rng(1)
    robot = load_robot_config("talos")
    sequence = ContactSequence("talos", (
        ContactPhase(0.5, (ContactPatch("left_sole", np.array([0, 0.1, 0.0])),
                           ContactPatch("right_sole", np.array([0, -0.1, 0.0])))),
        ContactPhase(0.5, (ContactPatch("left_sole", np.array([0, 0.1, 0.0])),))), 7)
    times = np.linspace(0.0, 1.0, 11)
    n = len(times)
    in_double = times < 0.5 - 1e-12  # the right sole lifts off at 0.5 s
    forces = {"left_sole": rng.normal(size=(n, 4, 3)),
              "right_sole": rng.normal(size=(n, 4, 3)) * in_double[:, None, None]}
    trajectory = CentroidalTrajectory(times, rng.normal(size=(n, 3)), rng.normal(size=(n, 3)),
                                      rng.normal(size=(n, 3)), rng.normal(size=(n, 3)), rng.normal(size=(n, 3)),
                                      forces, 90.0, 7)
    msg = cv.trajectory_to_msg(trajectory, sequence, robot, 100.0, "world")
    assert len(msg.knots) == n and all(k.plan_id == 7 for k in msg.knots)
    # a knot on the boundary belongs to the phase that starts there: from it on only the left sole
    assert [len(k.contacts) for k in msg.knots] == [2] * 5 + [1] * 6
    back = cv.trajectory_from_msg(msg, 100.0, 90.0)
    assert np.allclose(back.times, times, atol=1e-8)
    for name in ("com", "com_velocity", "com_acceleration", "angular_momentum", "angular_momentum_rate"):
        assert np.allclose(getattr(back, name), getattr(trajectory, name), atol=1e-12)
    assert np.allclose(back.contact_forces["left_sole"], forces["left_sole"])
    assert np.allclose(back.contact_forces["right_sole"], forces["right_sole"])
    # wrench = resultant of the point forces, torque about the patch centre
    knot = msg.knots[0].contacts[0]
    points = np.array([cv.xyz_of(p.position) for p in knot.points])
    f = np.array([cv.xyz_of(p.force) for p in knot.points])
    assert np.allclose(cv.xyz_of(knot.wrench.force), f.sum(0))
    assert np.allclose(cv.xyz_of(knot.wrench.torque), np.cross(points - points.mean(0), f).sum(0))
    assert np.allclose(points[:, 2], 0.0) and np.isclose(points[:, 0].max(), robot.effectors["left_sole"].half_length)


def test_time_conversion_round_trip():
    rng = np.random.default_rng(2)
    for seconds in rng.uniform(0, 2e9, 50):
        assert abs(cv.time_from_msg(cv.time_to_msg(seconds)) - seconds) < 1e-6
        assert cv.time_to_msg(seconds).nanosec < 1_000_000_000


def test_plan_conversion_checks_quaternion_and_contact_type():
    robot = load_robot_config("talos")
    plan = lpg_msgs.ContactPlan(phases=[lpg_msgs.ContactPhase(duration=1.0, contacts=[
        lpg_msgs.ContactPatch(effector="left_sole"), lpg_msgs.ContactPatch(effector="right_sole")])])
    plan.phases[0].contacts[1].placement.orientation.w = 0.5
    with pytest.raises(PlanError) as error:
        cv.plan_from_msg(plan, robot, 1)
    assert (error.value.reason, error.value.phase, error.value.field) == \
        ("bad_quaternion", 0, "contacts[1].placement.orientation")
    plan.phases[0].contacts[1].placement.orientation.w = 1.0
    plan.phases[0].contacts[0].contact_type = lpg_msgs.ContactPatch.TYPE_POINT
    with pytest.raises(PlanError) as error:
        cv.plan_from_msg(plan, robot, 1)
    assert (error.value.reason, error.value.field) == ("bad_field", "contacts[0].contact_type")


def test_compact_plan_expands_like_the_scenario_loader():
    import yaml

    from centroidal_lpg.publish_plan import plan_msg_from_dict
    from centroidal_lpg.scenario import load_scenario, scenario_path

    robot = load_robot_config("talos")
    data = yaml.safe_load(scenario_path("flat_walk").read_text())
    msg = plan_msg_from_dict(data)
    assert msg.steps and not msg.phases
    from_msg = cv.plan_from_msg(msg, robot, 1)
    expected = load_scenario("flat_walk").sequence
    assert [p.duration for p in from_msg.phases] == pytest.approx([p.duration for p in expected.phases])
    assert [p.effectors for p in from_msg.phases] == [p.effectors for p in expected.phases]


def test_message_from_dict_fails_on_unknown_keys_and_keeps_defaults():
    plan = cv.message_from_dict(lpg_msgs.ContactPlan, {"robot": "talos", "phases": [
        {"duration": 0.5, "contacts": [{"effector": "left_sole", "placement": {"position": {"y": 0.1}}}]}]})
    assert plan.swing_duration == 0.8 and plan.phases[0].contacts[0].placement.orientation.w == 1.0
    assert plan.phases[0].contacts[0].placement.position.y == 0.1
    with pytest.raises(KeyError, match="phases\\[0\\].contacts\\[0\\].frction"):
        cv.message_from_dict(lpg_msgs.ContactPlan, {"phases": [{"contacts": [{"frction": 1.0}]}]})
    with pytest.raises(TypeError):
        cv.message_from_dict(lpg_msgs.ContactPlan, {"phases": {"duration": 1.0}})
