"""Second-order whole-body IK (wb_ik): initial posture, holding, reaching,
limits, whole motions on quasi-static references, feasibility report."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from centroidal_lpg.contacts import ContactPatch, ContactPhase, ContactSequence
from centroidal_lpg.exceptions import ConfigError
from centroidal_lpg.robot import load_robot
from centroidal_lpg.scenario import load_scenario
from centroidal_lpg.trajectory import GRAVITY, CentroidalState
from wb_ik import IkError, IkSettings, WholeBodyIk
from wb_ik.feasibility import JointLimits, feasibility_report, generalized_forces
from wb_ik.motions import solo_crawl, talos_flat_walk, talos_stairs
from wb_ik.reference import contact_point_forces, quasi_static_reference
from wb_ik.ik import swing_share
from wb_ik.settings import LimitSettings, RobotLimitOverride, SwingYield
from wb_ik.swing import SwingInterval

DT = 0.005


def static_state(com: np.ndarray, time: float = 0.0) -> CentroidalState:
    zero = np.zeros(3)
    return CentroidalState(time, np.asarray(com, dtype=float), zero, zero, zero, zero)


def feet_sequence(robot_name: str = "talos", phases: list[float] | None = None) -> ContactSequence:
    """Standing on the feet of the reference posture (put on the ground)."""
    robot = load_robot(robot_name)
    names = [n for n, e in robot.config.effectors.items() if robot_name != "talos" or e.kind == "planar"]
    patches = tuple(ContactPatch(n, robot.transform_effector_to_world(robot.q_reference, n)[:3, 3] * [1, 1, 0])
                    for n in names)
    return ContactSequence(robot_name, tuple(ContactPhase(d, patches) for d in (phases or [5.0])))


def effector_placements(robot, q: np.ndarray) -> dict[str, pin.SE3]:
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    return {name: data.oMf[frame].copy() for name, frame in robot.frame_ids.items()}


def run(ik: WholeBodyIk, sequence: ContactSequence, reference, duration: float) -> list:
    """Steps over ``duration`` with ``reference(t) -> CentroidalState``; the configurations."""
    configurations = [ik.q.copy()]
    for k in range(int(round(duration / DT))):
        step = ik.step(k * DT, reference(k * DT), sequence, DT)
        assert step.ok, step.status
        configurations.append(step.q.copy())
    return configurations


# ----------------------------------------------------------------- settings
def test_settings_file_loads_and_bad_values_are_rejected(tmp_path):
    settings = IkSettings.from_yaml()
    assert settings.contact.kp > 0 and 0 < settings.swing_shape.lift_fraction <= 0.5
    assert settings.robots["solo12"].effort_limit == pytest.approx(2.7)
    for text, key in [("swing_shape: {lift_fraction: 0.7}", "swing_shape"),
                      ("com: {weight: -1}", "com"),
                      ("com: {wieght: 1}", "com.wieght"),
                      ("postures: {}", "postures"),
                      ("limits: {horizon: fast}", "limits.horizon"),
                      ("swing_yield: {landing: 1.0}", "swing_yield")]:
        path = tmp_path / "ik.yaml"
        path.write_text(text)
        with pytest.raises(ConfigError) as error:
            IkSettings.from_yaml(path)
        assert error.value.key == key


def test_the_dataclass_defaults_are_the_shipped_settings():
    # a YAML that omits a section falls back to these defaults: they must not
    # silently differ from config/ik.yaml (robot overrides are the file's own)
    shipped = IkSettings.from_yaml()
    assert dataclasses.replace(IkSettings(), robots=shipped.robots) == shipped


def test_the_swing_yields_to_a_lagging_com_and_has_its_weight_back_by_touch_down():
    rule = SwingYield(com_error=0.01, landing=0.7)
    swing = SwingInterval("left_sole", 1.0, 2.0, None, None)
    assert swing_share(rule, swing, 1.3, 0.005) == 1.0  # the CoM on track
    assert swing_share(rule, swing, 1.3, 0.03) == pytest.approx(1 / 9)  # (10 mm / 30 mm)^2 in the air
    assert swing_share(rule, swing, 1.85, 0.03) == pytest.approx(1 / 9 + 8 / 9 * 0.5)  # half-way through landing
    assert swing_share(rule, swing, 2.0, 0.03) == pytest.approx(1.0)
    assert swing_share(SwingYield(com_error=0.0), swing, 1.3, 0.5) == 1.0  # off


# ------------------------------------------------------ initial configuration
@pytest.mark.parametrize("robot_name", ["talos", "solo12"])
def test_initial_configuration_places_the_first_contacts(robot_name):
    robot = load_robot(robot_name)
    sequence = feet_sequence(robot_name)
    ik = WholeBodyIk(robot)
    target = robot.com(robot.q_reference) * [1, 1, 0.97] + [0.01, -0.01, 0.0]
    q0 = ik.initial_configuration(sequence, com_world=target)
    placements = effector_placements(robot, q0)
    for patch in sequence.phases[0].contacts:
        placement = placements[patch.effector]
        np.testing.assert_allclose(placement.translation, patch.position_world, atol=1e-8)
        if robot.config.effectors[patch.effector].kind == "planar":
            np.testing.assert_allclose(placement.rotation, patch.rotation_world, atol=1e-8)
    np.testing.assert_allclose(robot.com(q0), target, atol=1e-4)
    positions = ik.limits.positions(q0)
    margin = ik.settings.limits.position_margin
    assert np.all(positions >= ik.limits.lower + margin - 1e-9)
    assert np.all(positions <= ik.limits.upper - margin + 1e-9)


def test_initial_configuration_reports_what_cannot_be_reached():
    robot = load_robot("talos")
    ik = WholeBodyIk(robot)
    with pytest.raises(IkError) as error:
        ik.initial_configuration(feet_sequence(), com_world=[0.0, 0.0, 1.5])
    assert error.value.reason == "unreachable_com" and error.value.residual > 0.3
    apart = (ContactPatch("left_sole", np.array([0.0, 0.9, 0.0])), ContactPatch("right_sole", np.array([0.0, -0.9, 0.0])))
    with pytest.raises(IkError) as error:
        ik.initial_configuration(ContactSequence("talos", (ContactPhase(1.0, apart),)))
    assert error.value.reason == "unreachable_contact"


# ------------------------------------------------------------ holding still
@pytest.mark.parametrize("robot_name", ["talos", "solo12"])
def test_static_stance_is_held_for_seconds(robot_name):
    robot = load_robot(robot_name)
    sequence = feet_sequence(robot_name)
    ik = WholeBodyIk(robot)
    q0 = ik.initial_configuration(sequence)
    ik.reset(q0)
    com = robot.com(q0)
    configurations = run(ik, sequence, lambda t: static_state(com, t), 3.0)
    start = effector_placements(robot, q0)
    for q in configurations[::40] + [configurations[-1]]:
        assert np.abs(pin.difference(robot.model, q0, q)).max() < 1e-5
        np.testing.assert_allclose(robot.com(q), com, atol=1e-6)
        for patch in sequence.phases[0].contacts:
            np.testing.assert_allclose(effector_placements(robot, q)[patch.effector].translation,
                                       start[patch.effector].translation, atol=1e-7)


def test_com_moved_between_the_feet_converges_and_the_feet_stay():
    robot = load_robot("talos")
    sequence = feet_sequence()
    ik = WholeBodyIk(robot)
    q0 = ik.initial_configuration(sequence)
    ik.reset(q0)
    target = robot.com(q0) + [0.02, 0.06, -0.03]
    # 3 s: the CoM feedback is soft (kp 25 /s^2, kd 10 /s, critically damped at 5 rad/s)
    configurations = run(ik, sequence, lambda t: static_state(target, t), 3.0)
    np.testing.assert_allclose(robot.com(configurations[-1]), target, atol=1e-4)
    # The step asks ~30 m/s^2 of the CoM at first; the feet slip by the integration error only.
    start = effector_placements(robot, q0)
    for q in configurations[::10]:
        for name in ("left_sole", "right_sole"):
            placement = effector_placements(robot, q)[name]
            np.testing.assert_allclose(placement.translation, start[name].translation, atol=1e-4)
            np.testing.assert_allclose(placement.rotation, start[name].rotation, atol=1e-4)


# ----------------------------------------------------------------- reaching
def test_held_feet_stay_on_their_anchors_through_a_fast_step():
    # Joints at a few rad/s in the contacts' null space: the QP meets the contact constraints,
    # but a 10 ms step at constant acceleration slips the feet by its O(dt^3) terms; the
    # projection after the step puts them back.
    robot = load_robot("talos")
    sequence = feet_sequence()
    slips = {}
    for iterations in (0, 1):
        settings = dataclasses.replace(IkSettings.from_yaml(), contact=dataclasses.replace(
            IkSettings.from_yaml().contact, projection_iterations=iterations))
        ik = WholeBodyIk(robot, settings)
        q0 = ik.initial_configuration(sequence)
        data = robot.model.createData()
        pin.computeJointJacobians(robot.model, data, q0)
        pin.updateFramePlacements(robot.model, data)
        feet = [robot.frame_ids[n] for n in ("left_sole", "right_sole")]
        jacobian = np.vstack([pin.getFrameJacobian(robot.model, data, f, pin.LOCAL_WORLD_ALIGNED) for f in feet])
        v0 = np.random.default_rng(3).uniform(-3.0, 3.0, robot.model.nv)
        v0 -= np.linalg.pinv(jacobian) @ (jacobian @ v0)  # feet at rest
        ik.reset(q0, v0)
        before = effector_placements(robot, q0)
        step = ik.step(0.0, static_state(robot.com(q0)), sequence, 0.01)
        assert step.ok
        after = effector_placements(robot, step.q)
        slips[iterations] = max(np.linalg.norm(after[n].translation - before[n].translation)
                                for n in ("left_sole", "right_sole"))
    assert slips[0] > 5e-6 and slips[1] < slips[0] / 50


def test_gripper_reaches_a_target_and_holds_it():
    robot = load_robot("talos")
    feet = feet_sequence().phases[0].contacts
    target = np.array([0.35, 0.35, 0.95])
    hand = ContactPatch("left_gripper", target)
    sequence = ContactSequence("talos", (ContactPhase(0.2, feet), ContactPhase(1.0, feet),
                                         ContactPhase(0.8, feet + (hand,))))
    ik = WholeBodyIk(robot)
    q0 = ik.initial_configuration(sequence)
    ik.reset(q0)
    com = robot.com(q0)
    configurations = run(ik, sequence, lambda t: static_state(com, t), 2.0)
    grip_index = int(round(1.2 / DT))
    for q in configurations[grip_index:]:
        np.testing.assert_allclose(effector_placements(robot, q)["left_gripper"].translation, target, atol=1e-3)
    assert np.linalg.norm(effector_placements(robot, q0)["left_gripper"].translation - target) > 0.2


# ------------------------------------------------------------------- limits
def test_acceleration_bounds_keep_the_next_sample_within_limits():
    robot = load_robot("talos")
    limits = JointLimits.from_model(robot.model)
    settings = LimitSettings(position_margin=0.005, horizon=0.05, velocity_fraction=1.0)
    rng = np.random.default_rng(20)
    low, high = limits.inner_bounds(settings.position_margin)
    for _ in range(200):
        q = robot.q_reference.copy()
        q[limits.q_index] = rng.uniform(low, high)
        v = np.zeros(robot.model.nv)
        v[limits.v_index] = rng.uniform(-1, 1, len(limits.v_index)) * limits.velocity
        lower, upper = limits.acceleration_bounds(q, v, DT, settings)
        assert np.all(lower <= upper)
        for a in (lower, upper, rng.uniform(lower, upper)):
            reached = q[limits.q_index] + v[limits.v_index] * DT + 0.5 * a * DT**2
            assert np.all(reached >= low - 1e-9) and np.all(reached <= high + 1e-9)


def test_joint_limits_hold_when_the_com_reference_is_out_of_reach():
    # The CoM is asked to rise 25 cm, beyond straight legs: the knees must stop at their limit.
    robot = load_robot("talos")
    sequence = feet_sequence(phases=[2.0])
    ik = WholeBodyIk(robot)
    q0 = ik.initial_configuration(sequence)
    ik.reset(q0)
    start = robot.com(q0)
    configurations = np.array(run(ik, sequence, lambda t: static_state(start + [0, 0, 0.25 * min(t, 1.0)], t), 2.0))
    positions = ik.limits.positions(configurations)
    assert np.all(positions >= ik.limits.lower - 1e-9) and np.all(positions <= ik.limits.upper + 1e-9)
    knees = [ik.limits.names.index(n) for n in ("leg_left_4_joint", "leg_right_4_joint")]
    margin = ik.settings.limits.position_margin
    np.testing.assert_allclose(positions[-1, knees], ik.limits.lower[knees] + margin, atol=2e-3)
    assert robot.com(configurations[-1])[2] > start[2] + 0.05
    # Stopped means at rest, not a velocity the contact projection undoes at every step.
    assert np.abs(ik.v[ik.limits.v_index[knees]]).max() < 1e-3


def test_zero_time_step_evaluates_without_moving():
    robot = load_robot("talos")
    sequence = feet_sequence()
    ik = WholeBodyIk(robot)
    q0 = ik.initial_configuration(sequence)
    ik.reset(q0)
    step = ik.step(0.0, static_state(robot.com(q0) + [0.0, 0.02, 0.0]), sequence, 0.0)
    assert step.ok and step.time == 0.0 and np.abs(step.a).max() > 0.1
    np.testing.assert_array_equal(step.q, q0)


# -------------------------------------------------------- feasibility report
@pytest.mark.slow  # 144 s of make test-quick at load 6 (2026-12-18)
def test_report_flags_torques_and_limit_violations():
    robot = load_robot("talos")
    sequence = feet_sequence(phases=[0.5])
    trajectory = quasi_static_reference(robot, sequence)
    weak = dataclasses.replace(IkSettings.from_yaml(), robots={"talos": RobotLimitOverride(effort_limit=5.0)})
    result = WholeBodyIk(robot, weak).track(sequence, trajectory, DT)
    assert not result.report.success and "effort limit" in result.report.message
    assert result.report.torque_ratio_max > 2.0
    # The same motion with a knee pushed past its limit on one sample.
    ik = WholeBodyIk(robot)
    q = result.q.copy()
    knee = ik.limits.q_index[ik.limits.names.index("leg_left_4_joint")]
    q[10, knee] = ik.limits.lower[ik.limits.names.index("leg_left_4_joint")] - 0.01
    report, _ = feasibility_report(robot, ik.limits, ik.settings.feasibility, ik.schedule(sequence),
                                   trajectory, result.times, q, result.v, result.a, result.ok)
    assert report.limit_violations == 1 and report.joint_limit_margin_min == pytest.approx(-0.01)
    assert not report.success


# --------------------------------------------------------- whole motions
@pytest.mark.slow
@pytest.mark.parametrize("name,robot_name,make,torques_within_limits", [
    ("flat walk", "talos", talos_flat_walk, True), ("stairs 15 cm", "talos", lambda: talos_stairs(0.15, count=1), False),
    ("crawl", "solo12", solo_crawl, True)])
def test_whole_motion_on_a_quasi_static_reference_is_tracked(name, robot_name, make, torques_within_limits):
    # Quasi-static stair climbing (CoM over the upper foot with the lower leg still behind)
    # takes TALOS's torso to its pitch limit: more torque than it has (the report says so).
    # There the IK runs without its torque rows: with them it keeps the torques it can and
    # gives up the CoM (37.8 mm RMS, 2026-12-18), and this test is about the report.
    robot = load_robot(robot_name)
    sequence = make()
    trajectory = quasi_static_reference(robot, sequence)
    settings = IkSettings.from_yaml()
    if not torques_within_limits:
        settings = dataclasses.replace(settings, limits=dataclasses.replace(settings.limits, effort_fraction=0.0))
    result = WholeBodyIk(robot, settings).track(sequence, trajectory, DT)
    report = result.report
    assert report.success == torques_within_limits, report.message
    assert (report.torque_ratio_max <= 1.0) == torques_within_limits
    assert report.com_rms_m <= 0.01 and report.contact_drift_m <= 0.001 and report.limit_violations == 0
    assert report.qp_failures == 0 and report.touchdown_error_m <= 0.005
    # The feet really went where the plan put them.
    final = effector_placements(robot, result.q[-1])
    for patch in sequence.phases[-1].contacts:
        np.testing.assert_allclose(final[patch.effector].translation, patch.position_world, atol=2e-3)


def test_flat_walk_scenario_schedule_runs_a_step():
    # The shipped scenario, one second of it on the quasi-static reference (no LPG needed).
    robot = load_robot("talos")
    sequence = load_scenario("flat_walk").sequence
    trajectory = quasi_static_reference(robot, sequence)
    ik = WholeBodyIk(robot)
    ik.reset(ik.initial_configuration(sequence, trajectory.com[0]))
    for k in range(int(1.0 / DT)):
        step = ik.step(k * DT, trajectory.state_at(k * DT), sequence, DT)
        assert step.ok
    assert "swing:right_sole" in step.residuals and "contact:left_sole" in step.residuals


def test_a_plan_sent_again_keeps_its_anchors_and_a_new_target_is_followed():
    robot = load_robot("talos")
    sequence = talos_flat_walk()
    trajectory = quasi_static_reference(robot, sequence)
    ik = WholeBodyIk(robot)
    ik.reset(ik.initial_configuration(sequence, trajectory.com[0]))
    swing_start = sequence.start_times[1]
    for k in range(int(round((swing_start + 0.2) / DT))):  # into the first swing (right sole)
        ik.step(k * DT, trajectory.state_at(k * DT), sequence, DT)
    t = (k + 1) * DT
    anchors = len(ik._anchors)
    same = ik.step(t, trajectory.state_at(t), sequence, DT)
    # The same history, then the plan in a new but equal object: no anchor added, same step.
    copy = ContactSequence(sequence.robot, tuple(sequence.phases), sequence.plan_id)
    ik2 = WholeBodyIk(robot)
    ik2.reset(ik2.initial_configuration(sequence, trajectory.com[0]))
    for j in range(k + 1):
        ik2.step(j * DT, trajectory.state_at(j * DT), sequence, DT)
    again = ik2.step(t, trajectory.state_at(t), copy, DT)
    assert len(ik2._anchors) == anchors
    np.testing.assert_allclose(again.q, same.q, atol=1e-12)
    # The swing's target moved 5 cm forward mid-swing: the sole lands there.
    moved = []
    for phase in sequence.phases[2:]:
        contacts = tuple(dataclasses.replace(p, position_world=p.position_world + [0.05, 0, 0])
                         if p.effector == "right_sole" else p for p in phase.contacts)
        moved.append(ContactPhase(phase.duration, contacts))
    replanned = ContactSequence(sequence.robot, tuple(sequence.phases[:2]) + tuple(moved), sequence.plan_id + 1)
    touchdown = sequence.start_times[2]
    for j in range(k + 2, int(round((touchdown + 0.1) / DT))):
        ik2.step(j * DT, trajectory.state_at(j * DT), replanned, DT)
    np.testing.assert_allclose(effector_placements(robot, ik2.q)["right_sole"].translation,
                               replanned.phases[2].contact("right_sole").position_world, atol=2e-3)


@pytest.mark.parametrize("robot_name", ["talos", "solo12"])
def test_consistent_contact_forces_leave_no_wrench_on_the_free_flyer(robot_name):
    # Forces balancing gravity about the CoM (the quasi-static reference's) at rest: the
    # free flyer needs nothing, and the joint torques are gravity's minus the forces'.
    robot = load_robot(robot_name)
    sequence = feet_sequence(robot_name)
    q0 = WholeBodyIk(robot).initial_configuration(sequence)
    forces = contact_point_forces(robot, sequence.phases[0], robot.com(q0), robot.mass * -GRAVITY)
    data = robot.model.createData()
    zero = np.zeros(robot.model.nv)
    tau = generalized_forces(robot, data, q0, zero, zero, forces)
    np.testing.assert_allclose(tau[:6], 0.0, atol=1e-6 * robot.mass * 9.81)
    gravity = pin.computeGeneralizedGravity(robot.model, data, q0)
    pin.framesForwardKinematics(robot.model, data, q0)
    expected = gravity.copy()
    for name, point_forces in forces.items():
        placement = data.oMf[robot.frame_ids[name]]
        jacobian = pin.computeFrameJacobian(robot.model, data, q0, robot.frame_ids[name],
                                            pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        for local, force in zip(robot.config.effectors[name].points_in_contact_frame, point_forces):
            # Linear Jacobian of the point: J_lin - [r]x J_ang, r from the frame origin.
            r = placement.rotation @ local
            skew = np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]])
            expected -= (jacobian[:3] - skew @ jacobian[3:]).T @ force
    np.testing.assert_allclose(tau[6:], expected[6:], atol=1e-8)


@pytest.mark.slow  # 14 s of make test-quick at load 6 (2026-12-18)
def test_angular_momentum_tracking_reduces_the_whole_body_momentum_error():
    """On TALOS's flat walk (quasi-static reference, L = 0) the swinging legs make
    L; the angular-momentum task (weight 0.05, kd 2) takes part of it back."""
    from wb_ik.motions import talos_flat_walk
    from wb_ik.reference import quasi_static_reference

    robot = load_robot("talos")
    sequence = talos_flat_walk()
    reference = quasi_static_reference(robot, sequence)
    shipped = IkSettings.from_yaml()
    errors = {}
    for weight in (0.0, 0.05):
        settings = dataclasses.replace(shipped, angular_momentum=dataclasses.replace(
            shipped.angular_momentum, weight=weight, kd=2.0))
        result = WholeBodyIk(robot, settings).track(sequence, reference, 0.01)
        data = robot.model.createData()
        momentum = np.array([np.asarray(pin.computeCentroidalMomentum(robot.model, data, q, v).angular)
                             for q, v in zip(result.q, result.v)])
        planned = np.array([reference.state_at(float(t)).angular_momentum for t in result.times])
        errors[weight] = float(np.sqrt(np.mean(np.sum((momentum - planned) ** 2, axis=1))))
        assert result.report.com_rms_m <= 0.01
    print(f"whole-body L RMS error [kg m^2/s]: {errors}")
    assert errors[0.05] < 0.8 * errors[0.0], errors


@pytest.mark.parametrize("fraction", [0.9, 0.35])
def test_joint_torques_stay_within_the_effort_fraction_with_the_planned_forces(fraction):
    """The QP's torque rows: with the reference's forces on the held feet, every joint
    torque of a step (recomputed here by RNEA minus J^T f) is within ``fraction`` of its
    effort limit, unless the step says no acceleration could keep it there. At 0.35 the
    legs' rows bind during the single supports (the knees hold ~40 % of 300 N m)."""
    from wb_ik.swing import ContactInterval

    robot = load_robot("talos")
    sequence = talos_flat_walk()
    reference = quasi_static_reference(robot, sequence)
    shipped = IkSettings.from_yaml()
    settings = dataclasses.replace(shipped, limits=dataclasses.replace(shipped.limits, effort_fraction=fraction))
    ik = WholeBodyIk(robot, settings)
    ik.reset(ik.initial_configuration(sequence, reference.com[0]))
    limits = ik.limits
    data = robot.model.createData()
    checked, binding = 0, 0
    for k in range(int(2.6 / 0.01)):
        t = k * 0.01
        state = reference.state_at(t)
        q, v = ik.q.copy(), ik.v.copy()
        step = ik.step(t, state, sequence, 0.01)
        assert step.ok, step.status
        if step.torque_relaxed:
            continue
        schedule = ik.schedule(sequence)
        forces = {name: np.asarray(f).reshape(-1, 3) for name, f in state.contact_forces.items()
                  if isinstance(schedule.active(name, t), ContactInterval)}
        tau = generalized_forces(robot, data, q, v, step.a, forces)[limits.v_index]
        ratio = np.abs(tau) / limits.effort
        assert ratio.max() <= fraction + 1e-6, (t, limits.names[int(np.argmax(ratio))], ratio.max())
        checked += 1
        binding += int(ratio.max() > fraction - 1e-4)
    assert checked > 200
    if fraction < 0.5:
        assert binding > 10  # the rows did bind: the bound above was a real constraint
