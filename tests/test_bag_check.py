"""``python -m centroidal_lpg.bag check``: the verifier passes a consistent
synthetic bag, and names the check, the time and the topic of each planted
error (a force removed at a touchdown, an angular-only error, a NaN, an effort
above the URDF limit); n/a fails under --require; an unreadable bag exits 2.
A short real run of the pipeline passes the centroidal checks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pipeline_fixtures import SHORT_PLAN, domain_id_for, lpg_msgs  # noqa: F401

from builtin_interfaces.msg import Time  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from centroidal_lpg.bag.__main__ import main  # noqa: E402
from centroidal_lpg.bag.check import BagData, Bounds, run_checks  # noqa: E402
from centroidal_lpg.bag.writer import BagWriter  # noqa: E402

GRAVITY = 9.81  # [m/s^2], Pinocchio's default
HALF_LENGTH, HALF_WIDTH = 0.10, 0.065  # TALOS sole [m] (config/robots/talos.yaml)
LEFT, RIGHT = np.array([0.0, 0.085, 0.0]), np.array([0.0, -0.085, 0.0])
RIGHT_LANDED = np.array([0.1, -0.085, 0.0])
# double support [0, 0.5], left foot [0.5, 1.0], double support again from 1.0 (right touchdown)
PHASES = [(0.5, {"left_sole": LEFT, "right_sole": RIGHT}), (0.5, {"left_sole": LEFT}),
          (0.5, {"left_sole": LEFT, "right_sole": RIGHT_LANDED})]
TIMES = np.round(np.arange(16) * 0.1, 9)  # knots and ticks [s]; 1.0 is the touchdown
TOUCHDOWN_S = 1.0
LIFT_Z = 0.2  # vertical CoM acceleration [m/s^2]: exercises the integration check


@pytest.fixture(scope="module")
def robot():
    """Joint names and limits, and mass of TALOS's URDF (Pinocchio directly)."""
    import pinocchio as pin

    from centroidal_lpg.robot import example_robot_data_dir

    model = pin.buildModelFromUrdf(str(example_robot_data_dir() / "talos_data/robots/talos_reduced.urdf"),
                                   pin.JointModelFreeFlyer())
    return model, float(pin.computeTotalMass(model))


def stamp(t: float) -> Time:
    ns = int(round(t * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def contacts_at(t: float) -> dict[str, np.ndarray]:
    """Patches of the phase holding t (the ending one at a boundary, as the lpg does)."""
    start = 0.0
    for duration, patches in PHASES:
        if t <= start + duration + 1e-9:
            return patches
        start += duration
    return PHASES[-1][1]


def state(t: float, mass: float) -> lpg_msgs.CentroidalState:
    """A consistent state: the CoM over the left sole's centre rises with
    constant acceleration; the left sole's four corners carry the weight
    equally (no torque about the CoM), the right sole nothing."""
    com = np.array([0.0, 0.085, 0.88 + 0.5 * LIFT_Z * t * t])
    msg = lpg_msgs.CentroidalState(plan_id=1)
    msg.header.stamp, msg.header.frame_id = stamp(t), "world"
    msg.com.x, msg.com.y, msg.com.z = com
    msg.com_velocity.z = LIFT_Z * t
    msg.com_acceleration.z = LIFT_Z
    corners = np.array([[1, 1, 0], [1, -1, 0], [-1, -1, 0], [-1, 1, 0]]) * [HALF_LENGTH, HALF_WIDTH, 0.0]
    for effector, origin in contacts_at(t).items():
        load = mass * (GRAVITY + LIFT_Z) / 4 if effector == "left_sole" else 0.0
        contact = lpg_msgs.ContactForce(effector=effector)
        for corner in corners:
            point = lpg_msgs.ContactPointForce()
            point.position.x, point.position.y, point.position.z = origin + corner
            point.force.z = load
            contact.points.append(point)
        contact.wrench.force.z = 4 * load
        msg.contacts.append(contact)
    return msg


def sequence() -> lpg_msgs.ContactSequence:
    msg = lpg_msgs.ContactSequence(plan_id=1, robot="talos")
    msg.header.stamp, msg.header.frame_id = stamp(0.0), "world"
    for duration, patches in PHASES:
        phase = lpg_msgs.ContactPhase(duration=duration)
        for effector, origin in patches.items():
            patch = lpg_msgs.ContactPatch(effector=effector, friction_coefficient=0.5)
            patch.placement.position.x, patch.placement.position.y, patch.placement.position.z = origin
            patch.placement.orientation.w = 1.0
            phase.contacts.append(patch)
        msg.phases.append(phase)
    return msg


def joint_state_cdr(msg: JointState) -> bytes:
    """CDR of a JointState by rosbags: rclpy pads a trailing empty sequence
    (no efforts) to 8 bytes, which rosbags refuses to read (DDS does not)."""
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    types = store.types
    header = types["std_msgs/msg/Header"](types["builtin_interfaces/msg/Time"](msg.header.stamp.sec,
                                                                            msg.header.stamp.nanosec),
                                            msg.header.frame_id)
    return bytes(store.serialize_cdr(types["sensor_msgs/msg/JointState"](
        header, list(msg.name), np.array(msg.position), np.array(msg.velocity), np.array(msg.effort)),
        "sensor_msgs/msg/JointState"))


def write_bag(path, robot, edit=None, efforts: bool = False):
    """A bag of a plan, a horizon over every knot, one reference per tick and
    joint states; ``edit(topic, t, msg)`` plants an error."""
    model, mass = robot
    writer = BagWriter(path)
    for topic, type_name in [("/contact_sequence", "lpg_msgs/msg/ContactSequence"),
                             ("/centroidal_trajectory", "lpg_msgs/msg/CentroidalTrajectory"),
                             ("/centroidal_reference", "lpg_msgs/msg/CentroidalState"),
                             ("/joint_states", "sensor_msgs/msg/JointState")]:
        writer.add_topic(topic, type_name, [])
    writer.write("/contact_sequence", 0, serialize_message(sequence()))
    horizon = lpg_msgs.CentroidalTrajectory(plan_id=1)
    horizon.header.stamp, horizon.header.frame_id = stamp(0.0), "world"
    for t in TIMES:
        knot = state(t, mass)
        if edit:
            edit("/centroidal_trajectory", t, knot)
        horizon.knots.append(knot)
    writer.write("/centroidal_trajectory", 1, serialize_message(horizon))
    names = [model.names[j] for j in range(2, model.njoints)]
    middle = (model.lowerPositionLimit[7:] + model.upperPositionLimit[7:]) / 2
    for t in TIMES:
        reference = state(t, mass)
        if edit:
            edit("/centroidal_reference", t, reference)
        writer.write("/centroidal_reference", int(round(t * 1e9)) + 2, serialize_message(reference))
        joints = JointState(name=names, position=middle.tolist(), velocity=[0.0] * len(names))
        joints.header.stamp, joints.header.frame_id = stamp(t), "world"
        if efforts:
            joints.effort = [0.0] * len(names)
            if edit:
                edit("/joint_states", t, joints)
        writer.write("/joint_states", int(round(t * 1e9)) + 3, joint_state_cdr(joints))
    writer.close()
    return path


def results(path) -> dict:
    return {r.name: r for r in run_checks(BagData.read(path), Bounds.from_yaml())}


def test_consistent_bag_passes(tmp_path, robot, capsys):
    path = write_bag(tmp_path / "bag", robot, efforts=True)
    assert main(["check", str(path)]) == 0
    by_name = results(path)
    # the centroidal and plan checks ran on every reference and knot
    for name in ("finite", "stamps", "newton_euler_linear", "newton_euler_angular", "integration_com",
                 "integration_com_velocity", "integration_angular_momentum", "friction", "cop", "contacts_plan",
                 "joint_position", "joint_velocity", "joint_effort"):
        assert by_name[name].status == "pass", by_name[name]
    assert by_name["newton_euler_linear"].samples == 2 * len(TIMES)
    # no base pose, no joint_trajectory: the whole-body checks say n/a, not pass
    for name in ("ik_com", "ik_angular_momentum", "whole_body_force", "whole_body_torque"):
        assert by_name[name].status == "n/a"
    assert "no bound broken" in capsys.readouterr().out


def test_force_removed_at_a_touchdown_fails_the_linear_check(tmp_path, robot, capsys):
    def remove(topic, t, msg):
        if topic == "/centroidal_trajectory" and math.isclose(t, TOUCHDOWN_S):
            msg.contacts[0].points[0].force.z = 0.0  # one corner of the left sole

    path = write_bag(tmp_path / "bag", robot, remove)
    assert main(["check", str(path)]) == 1
    out = capsys.readouterr().out
    worst = results(path)["newton_euler_linear"]
    assert worst.status == "FAIL" and worst.violations == 1
    assert worst.worst.time_s == pytest.approx(TOUCHDOWN_S) and worst.worst.topic == "/centroidal_trajectory"
    assert worst.worst.value == pytest.approx(robot[1] * (GRAVITY + LIFT_Z) / 4)
    row = next(line for line in out.splitlines() if line.startswith("newton_euler_linear"))
    assert "FAIL" in row and "t = 1.000 s /centroidal_trajectory knot 10" in row


def test_angular_only_error_fails_the_angular_check_alone(tmp_path, robot):
    def twist(topic, t, msg):
        if topic == "/centroidal_reference" and math.isclose(t, 0.3):
            msg.angular_momentum_rate.x = 0.5  # [N m], far above 1e-6 m g * 1 m

    by_name = results(write_bag(tmp_path / "bag", robot, twist))
    assert by_name["newton_euler_angular"].status == "FAIL"
    assert by_name["newton_euler_angular"].worst.time_s == pytest.approx(0.3)
    assert by_name["newton_euler_angular"].worst.topic == "/centroidal_reference"
    assert [r.name for r in by_name.values() if r.status == "FAIL"] == ["newton_euler_angular"]


def test_a_nan_fails_the_finite_check(tmp_path, robot, capsys):
    def poison(topic, t, msg):
        if topic == "/centroidal_reference" and math.isclose(t, 0.7):
            msg.com_velocity.y = float("nan")

    path = write_bag(tmp_path / "bag", robot, poison)
    assert main(["check", str(path)]) == 1
    finite = results(path)["finite"]
    assert finite.status == "FAIL" and finite.violations == 1
    assert finite.worst.time_s == pytest.approx(0.7) and finite.worst.topic == "/centroidal_reference"


def test_effort_above_the_urdf_limit_fails(tmp_path, robot):
    model, _ = robot
    joint = model.getJointId("leg_left_4_joint")
    limit = float(model.effortLimit[model.joints[joint].idx_v])

    def overload(topic, t, msg):
        if topic == "/joint_states" and math.isclose(t, 1.2):
            msg.effort[list(msg.name).index("leg_left_4_joint")] = 1.01 * limit

    effort = results(write_bag(tmp_path / "bag", robot, overload, efforts=True))["joint_effort"]
    assert effort.status == "FAIL" and effort.worst.value == pytest.approx(1.01)
    assert effort.worst.detail == "leg_left_4_joint" and effort.worst.time_s == pytest.approx(1.2)


def test_na_passes_unless_required(tmp_path, robot, capsys):
    path = write_bag(tmp_path / "bag", robot)
    assert results(path)["joint_effort"].status == "n/a"  # no efforts published
    assert main(["check", str(path)]) == 0
    assert main(["check", str(path), "--require", "joint_effort", "ik_com"]) == 1
    with pytest.raises(SystemExit):
        main(["check", str(path), "--require", "no_such_check"])


def test_unreadable_bag_or_unknown_robot_exits_2(tmp_path, robot):
    path = write_bag(tmp_path / "bag", robot)
    assert main(["check", str(path), "--robot", "nobody"]) == 2  # no URDF to check against
    (path / "metadata.yaml").unlink()
    assert main(["check", str(path)]) == 2
    for mcap in path.glob("*.mcap"):
        mcap.write_bytes(b"not an mcap file")
    (tmp_path / "bag" / "metadata.yaml").write_text("rosbag2_bagfile_information: {version: 9}\n")
    assert main(["check", str(path)]) == 2


def test_the_config_gives_every_bound_with_the_issue_values():
    import dataclasses

    import yaml

    from centroidal_lpg.bag.check import DEFAULT_BOUNDS

    assert set(yaml.safe_load(DEFAULT_BOUNDS.read_text())) == {f.name for f in dataclasses.fields(Bounds)}
    bounds = Bounds.from_yaml()
    assert (bounds.newton_euler_linear, bounds.newton_euler_angular, bounds.ik_com, bounds.whole_body) == \
        (1e-6, 1e-6, 0.01, 0.01)
    assert (bounds.ik_angular_momentum_relative, bounds.ik_angular_momentum_absolute) == (0.1, 1.0)
    # one fact: the checker holds plans to the friction margin the OCP plans with
    from centroidal_lpg.ocp import OcpSettings

    assert bounds.friction_margin == OcpSettings.from_yaml().friction_margin


@pytest.fixture(scope="module")
def real_run(tmp_path_factory):
    """A short stepped run of the whole pipeline (two steps, 10 Hz)."""
    from centroidal_lpg.run import RunOptions, SteppedPipeline

    folder = tmp_path_factory.mktemp("check_run")
    plan = folder / "two_steps.yaml"
    plan.write_text(SHORT_PLAN)
    options = RunOptions(scenario=str(plan), rate=10.0, horizon=1.0, bag=str(folder / "bag"),
                         domain_id=domain_id_for(41))
    with SteppedPipeline(options) as pipeline:
        assert pipeline.submit_scenario(str(plan)) is not None
        pipeline.run_plan(progress=False)
        bag = pipeline.close()
    return {r.name: r for r in run_checks(BagData.read(bag), Bounds.from_yaml())}


CENTROIDAL = ["finite", "stamps", "newton_euler_linear", "newton_euler_angular", "integration_com",
              "integration_com_velocity", "integration_angular_momentum", "friction", "cop", "contacts_plan",
              "ik_com", "joint_position", "joint_velocity"]


@pytest.mark.ros
@pytest.mark.parametrize("name", CENTROIDAL)
def test_real_run_passes(real_run, name):
    assert real_run[name].status == "pass", real_run[name]


@pytest.mark.ros
def test_real_run_has_no_force_on_a_lifting_foot(real_run):
    assert real_run["swing_force"].status == "pass", real_run["swing_force"]


def _status_bag(path, reports: list[tuple[str, str, float]]):
    """A bag of lpg/status reports (source, reason, stamp [s]) in the order given."""
    writer = BagWriter(path)
    writer.add_topic("/lpg/status", "lpg_msgs/msg/SolverStatus", [])
    for k, (source, reason, time_s) in enumerate(reports):
        msg = lpg_msgs.SolverStatus(source=source, error_reason=reason)
        msg.header.stamp = stamp(time_s)
        writer.write("/lpg/status", k + 1, serialize_message(msg))
    writer.close()
    return path


def test_status_stamps_go_forward_per_kind_of_report_not_across_reporters(tmp_path):
    """Several nodes report on lpg/status, each report stamped with the time it is about (an IK failure
    with its reference's): interleaved reporters pass, one kind of report going back fails."""
    interleaved = [("lpg", "", 1.0), ("ik", "stale_reference", 1.2), ("ik", "dynamics_infeasible", 1.05),
                   ("lpg", "", 1.1), ("ik", "dynamics_infeasible", 1.15)]
    assert results(_status_bag(tmp_path / "a", interleaved))["stamps"].status == "pass"
    back = interleaved + [("lpg", "", 1.02)]
    stamps = results(_status_bag(tmp_path / "b", back))["stamps"]
    assert stamps.status == "FAIL" and stamps.worst.value == pytest.approx(0.08)
    assert stamps.worst.topic == "/lpg/status"
