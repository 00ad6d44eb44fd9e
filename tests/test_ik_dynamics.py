"""Inverse dynamics of the IK's motion (wb_ik.dynamics): forces and torques
checked against an independent RNEA with the returned forces, inside the
friction cones and the effort limits; infeasible steps name their limit."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from centroidal_lpg.robot import load_robot
from wb_ik import IkSettings, WholeBodyIk
from wb_ik.dynamics import ContactLoad, InverseDynamics, contact_loads
from wb_ik.feasibility import generalized_forces
from wb_ik.motions import talos_flat_walk
from wb_ik.reference import quasi_static_reference


@pytest.fixture(scope="module")
def talos():
    robot = load_robot("talos")
    sequence = talos_flat_walk()
    ik = WholeBodyIk(robot)
    reference = quasi_static_reference(robot, sequence)
    ik.reset(ik.initial_configuration(sequence, reference.com[0]))
    states = []
    for k in range(160):  # double support, then into the first swing
        t = 0.005 * k
        q, v = ik.q.copy(), ik.v.copy()
        step = ik.step(t, reference.state_at(t), sequence, 0.005)
        states.append((t, q, v, step.a.copy()))
    return robot, ik, sequence, reference, states


def check_consistent(robot, limits, result, q, v, a, loads):
    """The result against pin.rnea with its own forces, the exact cones and the limits."""
    tau = generalized_forces(robot, robot.model.createData(), q, v, a, result.forces)
    assert np.abs(tau[:6]).max() <= 1e-6
    np.testing.assert_allclose(tau[limits.v_index], result.tau, atol=1e-9)
    np.testing.assert_allclose(tau[:6], result.base_residual, atol=1e-9)
    for load in loads:
        local = result.forces[load.effector] @ load.rotation  # rows: (t_x, t_y, n)
        assert np.all(local[:, 2] >= -0.05)
        assert np.all(np.hypot(local[:, 0], local[:, 1]) <= load.friction * local[:, 2] + 0.05)
    assert np.all(np.abs(result.tau) <= limits.effort + 0.05)


def test_forces_and_torques_satisfy_the_whole_body_dynamics(talos):
    robot, ik, sequence, reference, states = talos
    dynamics = InverseDynamics(robot, ik.limits, IkSettings.from_yaml().dynamics)
    schedule = ik.schedule(sequence)
    feasible = 0
    for t, q, v, a in states[::8]:
        loads = contact_loads(robot, schedule, t, reference.state_at(t))
        result = dynamics.solve(q, v, a, loads)
        assert result.status == "PROXQP_SOLVED"
        np.testing.assert_allclose(  # what the base rows miss, from RNEA, whatever the outcome
            generalized_forces(robot, robot.model.createData(), q, v, a, result.forces)[:6],
            result.base_residual, atol=1e-9)
        if result.feasible:
            feasible += 1
            assert result.binding is None and result.torque_ratio <= 1.0 + 0.05
            check_consistent(robot, ik.limits, result, q, v, a, loads)
    assert feasible >= 15  # of 20: the quasi-static walk is slow


def test_a_tiny_effort_limit_names_the_binding_joint(talos):
    robot, ik, sequence, reference, states = talos
    t, q, v, a = states[0]
    limits = dataclasses.replace(ik.limits, effort=np.full(len(ik.limits.effort), 1e-3))
    result = InverseDynamics(robot, limits).solve(q, v, a, contact_loads(robot, ik.schedule(sequence), t,
                                                                         reference.state_at(t)))
    assert not result.feasible
    assert result.binding.kind == "torque" and result.binding.name == result.worst_joint
    assert result.torque_ratio == pytest.approx(np.max(np.abs(result.tau) / 1e-3))
    assert result.torque_ratio > 1.0 and result.worst_joint in result.message


def test_a_push_beyond_friction_names_the_cone(talos):
    robot, ik, sequence, reference, states = talos
    t, q, v, a = states[0]
    loads = contact_loads(robot, ik.schedule(sequence), t, reference.state_at(t))
    slippery = [dataclasses.replace(load, friction=0.05) for load in loads]
    push = a.copy()
    push[0] += 3.0  # 3 m/s^2 forward of the whole body: 0.3 g > mu = 0.05
    result = InverseDynamics(robot, dataclasses.replace(ik.limits, effort=ik.limits.effort * 1e3)).solve(
        q, v, push, slippery)
    assert not result.feasible and result.binding.kind == "friction"
    assert result.binding.name in ("left_sole", "right_sole")
    assert np.linalg.norm(result.base_residual) > 1.0


def test_in_flight_the_base_rows_bind(talos):
    robot, ik, _, _, states = talos
    _, q, v, a = states[0]
    result = InverseDynamics(robot, ik.limits).solve(q, v, a, [])
    assert not result.feasible and result.binding.kind == "base_rows"
    assert result.base_residual[2] == pytest.approx(robot.mass * 9.81, rel=1e-2)  # the weight, unsupported


def test_a_load_with_the_wrong_point_count_is_refused(talos):
    from wb_ik import IkError

    robot, ik, _, _, states = talos
    _, q, v, a = states[0]
    with pytest.raises(IkError, match="left_sole"):
        InverseDynamics(robot, ik.limits).solve(q, v, a, [ContactLoad("left_sole", np.eye(3), 0.7, np.zeros((1, 3)))])
