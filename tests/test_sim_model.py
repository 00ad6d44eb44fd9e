"""MuJoCo model of TALOS against its Pinocchio model: state maps, mass and
inertia, dynamics, torque limits, pushes and measured contact wrenches."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from centroidal_lpg.robot import load_robot
from centroidal_lpg.trajectory import GRAVITY, CentroidalState
from wb_ik.sim import ControllerSettings, Push, SimSettings, Simulator, TrackingController, WholeBodyReference
from wb_ik.sim.controller import standing_forces


@pytest.fixture(scope="module")
def simulator(robot):
    return Simulator(robot)


def _random_state(robot, rng):
    model = robot.model
    lower = model.lowerPositionLimit.copy()
    upper = model.upperPositionLimit.copy()
    lower[:3], upper[:3] = -1.0, 1.0
    q = pin.randomConfiguration(model, lower, upper)
    v = rng.normal(scale=0.5, size=model.nv)
    return q, v


def test_state_maps_round_trip(robot, simulator):
    rng = np.random.default_rng(0)
    for _ in range(20):
        q, v = _random_state(robot, rng)
        qpos = simulator.mj.qpos_from_pinocchio(q)
        qvel = simulator.mj.qvel_from_pinocchio(q, v)
        q_back, v_back = simulator.mj.pinocchio_from_mujoco(qpos, qvel)
        np.testing.assert_allclose(q_back, q, atol=1e-12)
        np.testing.assert_allclose(v_back, v, atol=1e-12)


def test_mass_com_and_momentum_match_pinocchio(robot, simulator):
    """Same mass, CoM, CoM velocity and angular momentum about the CoM on
    random states: the models' inertias and the velocity maps agree."""
    assert simulator.model.body_mass.sum() == pytest.approx(robot.mass, rel=1e-9)
    data_pin = robot.model.createData()
    rng = np.random.default_rng(1)
    for _ in range(10):
        q, v = _random_state(robot, rng)
        simulator.reset(q, v)
        mujoco.mj_subtreeVel(simulator.model, simulator.data)
        momentum = pin.computeCentroidalMomentum(robot.model, data_pin, q, v)
        base = simulator.mj.base_body
        np.testing.assert_allclose(simulator.data.subtree_com[base], data_pin.com[0], atol=1e-9)
        np.testing.assert_allclose(simulator.data.subtree_linvel[base], momentum.linear / robot.mass, atol=1e-9)
        np.testing.assert_allclose(simulator.data.subtree_angmom[base], momentum.angular, atol=1e-8)
        measured = simulator.measure().centroidal
        np.testing.assert_allclose(measured.angular_momentum, momentum.angular, atol=1e-9)


def test_joint_bias_forces_match_rnea(robot, simulator):
    """Gravity and Coriolis torques of the joints agree with Pinocchio's RNEA
    (base at rest, random joint velocities)."""
    data_pin = robot.model.createData()
    rng = np.random.default_rng(2)
    for _ in range(10):
        q, v = _random_state(robot, rng)
        v[:6] = 0.0
        simulator.reset(q, v)
        tau = pin.rnea(robot.model, data_pin, q, v, np.zeros(robot.model.nv))
        bias = simulator.data.qfrc_bias[simulator.mj.qvel_index]
        np.testing.assert_allclose(bias, tau[6:], atol=1e-8 * max(1.0, np.abs(tau).max()))


def test_torques_are_clipped_to_urdf_limits(robot, simulator):
    limits = robot.model.effortLimit[6:]
    np.testing.assert_allclose(simulator.mj.effort_limit, limits)
    simulator.reset(robot.q_reference)
    simulator.step(np.full(len(limits), 1e6))
    applied = simulator.data.qfrc_actuator[simulator.mj.qvel_index]
    np.testing.assert_allclose(applied, limits)


def test_push_changes_momentum_by_its_impulse(robot):
    """Without gravity or ground contact, a push of F for T changes the
    measured CoM velocity by F T / m and nothing else does."""
    # No armature either: rotor inertia is outside the links and breaks momentum conservation.
    simulator = Simulator(robot, SimSettings(contact_effectors=(), armature=0.0))
    simulator.model.opt.gravity[:] = 0.0
    q = robot.q_reference.copy()
    q[2] += 2.0
    simulator.reset(q)
    force = np.array([30.0, -20.0, 10.0])
    simulator.push(Push(force, start_time=0.01, duration=0.1))
    zero = np.zeros(len(simulator.mj.joint_names))
    for _ in range(int(0.2 / simulator.timestep)):
        simulator.step(zero)
    measured = simulator.measure().centroidal
    # 1e-3: the implicit integration of the joint damping does not conserve
    # momentum exactly; a wrong frame or duration would be off by far more.
    np.testing.assert_allclose(measured.com_velocity, force * 0.1 / robot.mass, rtol=1e-3)


def test_standing_contact_wrenches_carry_the_weight(robot):
    """Standing with the controller: the measured ground forces sum to the
    weight, their centre of pressure is under the CoM, the measured CoM
    acceleration (from the wrenches) is ~0, and the posture holds."""
    simulator = Simulator(robot)
    q0 = robot.q_reference.copy()
    simulator.reset(q0)
    controller = TrackingController(robot, simulator.mj.effort_limit, simulator.mj.joint_damping,
                                    simulator.settings.armature, ControllerSettings.joint_space())
    contacts = ("left_sole", "right_sole")
    measured = simulator.measure()
    reference = WholeBodyReference(0.0, q0, np.zeros(robot.model.nv), np.zeros(robot.model.nv), contacts,
                                   standing_forces(robot, q0, contacts), measured.centroidal)
    for _ in range(int(0.5 / simulator.timestep)):
        measured = simulator.measure()
        simulator.step(controller.compute(measured.q, measured.v, reference).torque)
    measured = simulator.measure()
    total = sum(w.force_world for w in measured.contact_wrenches.values())
    np.testing.assert_allclose(total, -robot.mass * GRAVITY, rtol=0, atol=0.01 * robot.mass * 9.81)
    np.testing.assert_allclose(measured.centroidal.com_acceleration, 0.0, atol=0.1)
    moment = sum(np.cross(w.position_world, w.force_world) + w.torque_world
                 for w in measured.contact_wrenches.values())
    cop_xy = np.array([-moment[1], moment[0]]) / total[2]
    np.testing.assert_allclose(cop_xy, measured.centroidal.com[:2], atol=0.005)
    assert np.linalg.norm(pin.difference(robot.model, measured.q, q0)[6:], np.inf) < 0.02


def test_quadruped_stands_on_point_feet():
    """Nothing is biped-specific: Solo-12 on four spheres holds its CoM and
    the measured ground forces carry its weight."""
    from wb_ik.sim.model import POINT_FOOT_RADIUS

    robot = load_robot("solo12")
    simulator = Simulator(robot)
    assert set(simulator.mj.sole_geoms) == set(robot.config.effectors)
    q0 = robot.q_reference.copy()
    lowest = min(robot.transform_effector_to_world(q0, e)[2, 3] for e in robot.config.effectors)
    q0[2] -= lowest - POINT_FOOT_RADIUS
    simulator.reset(q0)
    contacts = tuple(robot.config.effectors)
    controller = TrackingController(robot, simulator.mj.effort_limit, simulator.mj.joint_damping,
                                    simulator.settings.armature, ControllerSettings.task_space())
    com0 = robot.com(q0)
    zero = np.zeros(3)
    reference = WholeBodyReference(0.0, q0, np.zeros(robot.model.nv), np.zeros(robot.model.nv), contacts,
                                   standing_forces(robot, q0, contacts),
                                   CentroidalState(0.0, com0, zero, zero, zero, zero))
    for _ in range(int(0.5 / simulator.timestep)):
        measured = simulator.measure()
        simulator.step(controller.compute(measured.q, measured.v, reference).torque)
    measured = simulator.measure()
    assert set(measured.contact_wrenches) == set(contacts)
    total = sum(w.force_world for w in measured.contact_wrenches.values())
    np.testing.assert_allclose(total, -robot.mass * GRAVITY, atol=0.01 * robot.mass * 9.81)
    np.testing.assert_allclose(measured.centroidal.com, com0, atol=0.005)


@pytest.mark.parametrize("name", ["exp2_stairs", "exp3_handrail"])
def test_scenario_terrain_is_in_the_world(robot, name):
    """The scenario's terrain boxes are static MuJoCo boxes at their poses and
    sizes, with the ground's friction, and every planned sole placement lies
    on the surface a vertical ray meets (the stairs exist physically)."""
    from centroidal_lpg.scenario import load_scenario

    scenario = load_scenario(name)
    settings = SimSettings(contact_effectors=(), terrain=scenario.terrain)
    simulator = Simulator(robot, settings)
    simulator.reset(robot.q_reference)
    model, data = simulator.model, simulator.data
    assert len(simulator.mj.terrain_geoms) == len(scenario.terrain)
    for geom, box in zip(simulator.mj.terrain_geoms, scenario.terrain):
        assert model.geom_type[geom] == mujoco.mjtGeom.mjGEOM_BOX
        assert model.geom_bodyid[geom] == 0  # the world body: static
        np.testing.assert_allclose(data.geom_xpos[geom], box.center_world, atol=1e-12)
        np.testing.assert_allclose(data.geom_xmat[geom].reshape(3, 3), box.rotation_world, atol=1e-9)
        np.testing.assert_allclose(2 * model.geom_size[geom], box.size, atol=1e-12)
        assert model.geom_friction[geom, 0] == settings.ground_friction
    geom_hit = np.zeros(1, dtype=np.int32)
    soles = [c for phase in scenario.sequence.phases for c in phase.contacts if c.effector.endswith("sole")]
    for patch in soles:
        top = patch.position_world + np.array([0.0, 0.0, 1.0])
        depth = mujoco.mj_ray(model, data, top, np.array([0.0, 0.0, -1.0]), None, 1, -1, geom_hit)
        assert depth == pytest.approx(1.0, abs=1e-9), f"{patch.effector} at {patch.position_world}"
    assert max(c.position_world[2] for c in soles) > 0.5  # the top stairs were probed, not the ground
