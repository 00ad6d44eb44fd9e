"""Centroidal OCP: transcription, derivatives, solutions and receding horizon."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import yaml

from centroidal_lpg.cwc import build_quadratic_cwc, force_distribution
from centroidal_lpg.dynamics import G0, GRAVITY
from centroidal_lpg.exceptions import ConfigError, PlanError
from centroidal_lpg.mpc import RecedingHorizon
from centroidal_lpg.ocp import CentroidalOcp, OcpSettings, build_grid, initial_state
from centroidal_lpg.ocp.settings import DEFAULT_PATH

INTERVALS = 40


@pytest.fixture(scope="module")
def force_ocp(robot):
    return CentroidalOcp(robot, OcpSettings(control="forces"), INTERVALS)


@pytest.fixture(scope="module")
def wrench_ocp(robot):
    return CentroidalOcp(robot, OcpSettings(control="wrench"), INTERVALS)


@pytest.fixture(scope="module")
def force_solution(force_ocp, sequence):
    return force_ocp.solve(sequence)


@pytest.fixture(scope="module")
def wrench_solution(wrench_ocp, sequence):
    return wrench_ocp.solve(sequence)


def test_grid_puts_a_node_on_every_switch(sequence):
    grid = build_grid(sequence, 0.3, 2.0, 20)
    ends = np.cumsum([p.duration for p in sequence.phases])
    inside = ends[(ends > 0.3) & (ends < 2.3)]
    assert all(np.min(np.abs(grid.times - t)) < 1e-12 for t in inside)
    assert grid.intervals == 20 and np.all(grid.durations > 0)
    assert grid.times[0] == pytest.approx(0.3) and grid.times[-1] == pytest.approx(2.3)
    for k, phase_index in enumerate(grid.phase_of_interval):
        middle = 0.5 * (grid.times[k] + grid.times[k + 1])
        assert sequence.phase_index_at(middle) == phase_index


def test_grid_past_the_end_is_at_rest(sequence):
    grid = build_grid(sequence, sequence.duration - 0.5, 2.0, 10)
    assert grid.times[grid.at_rest_from] >= sequence.duration - 1e-3
    assert grid.at_rest_from < len(grid.times)


def _rk4_reference(state: np.ndarray, wrench0: np.ndarray, wrench1: np.ndarray, reference: np.ndarray,
                   h: float, steps: int = 2000) -> np.ndarray:
    """Fine RK4 of the centroidal dynamics with a linearly interpolated wrench."""

    def derivative(t: float, x: np.ndarray) -> np.ndarray:
        w = wrench0 + (wrench1 - wrench0) * t / h
        acceleration = G0 * w[:3] + GRAVITY
        momentum_rate = G0 * (w[3:] + np.cross(reference - x[:3], w[:3]))
        return np.concatenate([x[3:6], acceleration, momentum_rate])

    x, dt = state.copy(), h / steps
    for i in range(steps):
        t = i * dt
        k1 = derivative(t, x)
        k2 = derivative(t + dt / 2, x + dt / 2 * k1)
        k3 = derivative(t + dt / 2, x + dt / 2 * k2)
        k4 = derivative(t + dt, x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def _random_stage_point(ocp: CentroidalOcp, rng: np.random.Generator):
    X = np.concatenate([rng.normal(size=3) * 0.3 + [0, 0, 0.9], rng.normal(size=6) * 0.2,
                        [0.1, -0.05, 1.0], rng.normal(size=3) * 0.05])
    U = np.concatenate([rng.normal(size=ocp.force_size) * 0.1, [0.05, 0.1, 0.9], rng.normal(size=3) * 0.05])
    p_int = np.zeros(ocp.interval_parameter_size)
    p_int[0] = rng.uniform(0.05, 0.4)
    p_int[1:4] = rng.normal(size=3) * 0.2
    for index in range(len(ocp.slots)):
        base = 4 + 13 * index
        p_int[base] = 1.0
        p_int[base + 1:base + 4] = rng.normal(size=3) * 0.1
        p_int[base + 4:base + 13] = np.eye(3).reshape(-1)
    return X, U, p_int


def test_exact_integration_matches_fine_rk4(wrench_ocp):
    rng = np.random.default_rng(0)
    for _ in range(5):
        X, U, p_int = _random_stage_point(wrench_ocp, rng)
        x_next = np.asarray(wrench_ocp.stage(X, U, p_int)[0]).ravel()
        reference = _rk4_reference(X[:9], X[9:15], U[-6:], p_int[1:4], p_int[0])
        assert np.max(np.abs(x_next[:9] - reference)) < 1e-9
        assert np.allclose(x_next[9:15], U[-6:])


def _finite_difference_jacobian(function, point: np.ndarray, step: float = 1e-6) -> np.ndarray:
    base = np.asarray(function(point)).ravel()
    columns = []
    for i in range(len(point)):
        shifted = point.copy()
        shifted[i] += step
        back = point.copy()
        back[i] -= step
        columns.append((np.asarray(function(shifted)).ravel() - np.asarray(function(back)).ravel()) / (2 * step))
    return np.array(columns).T.reshape(len(base), len(point))


@pytest.mark.parametrize("control", ["forces", "wrench"])
def test_stage_derivatives_match_finite_differences(control, force_ocp, wrench_ocp):
    import casadi as ca

    ocp = force_ocp if control == "forces" else wrench_ocp
    rng = np.random.default_rng(1)
    X_sym = ca.SX.sym("X", ocp.stage_state_size)
    U_sym = ca.SX.sym("U", ocp.control_size)
    for _ in range(3):
        X, U, p_int = _random_stage_point(ocp, rng)
        z = np.concatenate([X, U])
        out = ocp.stage(X_sym, U_sym, p_int)
        stacked = ca.vertcat(out[0], out[1])
        jacobian = ca.Function("j", [X_sym, U_sym], [ca.jacobian(stacked, ca.vertcat(X_sym, U_sym))])
        value = ca.Function("v", [X_sym, U_sym], [stacked])
        split = ocp.stage_state_size
        analytic = np.asarray(jacobian(X, U))
        numeric = _finite_difference_jacobian(lambda v: value(v[:split], v[split:]), z)
        assert np.max(np.abs(analytic - numeric)) < 1e-5 * max(1.0, np.max(np.abs(analytic)))


def test_cone_derivatives_match_finite_differences(force_ocp):
    import casadi as ca

    rng = np.random.default_rng(2)
    X_sym, f_sym = ca.SX.sym("X", force_ocp.stage_state_size), ca.SX.sym("f", force_ocp.force_size)
    p_node = np.zeros(force_ocp.node_parameter_size)
    p_node[:3 * force_ocp.point_count] = rng.normal(size=3 * force_ocp.point_count) * 0.2
    for index in range(len(force_ocp.slots)):
        base = 3 * force_ocp.point_count + 5 * index
        p_node[base:base + 3] = rng.normal(size=3)
        p_node[base:base + 3] /= np.linalg.norm(p_node[base:base + 3])
        p_node[base + 3], p_node[base + 4] = 0.5, 1.0
    expression = force_ocp.node_constraints(X_sym, f_sym, p_node)
    jacobian = ca.Function("j", [X_sym, f_sym], [ca.jacobian(expression, ca.vertcat(X_sym, f_sym))])
    value = ca.Function("v", [X_sym, f_sym], [expression])
    X = rng.normal(size=force_ocp.stage_state_size)
    f = rng.normal(size=force_ocp.force_size) * 0.2
    split = force_ocp.stage_state_size
    numeric = _finite_difference_jacobian(lambda v: value(v[:split], v[split:]), np.concatenate([X, f]))
    assert np.max(np.abs(np.asarray(jacobian(X, f)) - numeric)) < 1e-6


def test_proxy_cost_gradient_matches_finite_differences(force_ocp, sequence):
    import casadi as ca

    com = ca.SX.sym("c", 3)
    p_int = np.zeros(force_ocp.interval_parameter_size)
    p_int[0] = 0.1
    phase = sequence.phases[0]
    for index, slot in enumerate(force_ocp.slots):
        base = 4 + 13 * index
        patch = phase.contact(slot.name)
        p_int[base + 4:base + 13] = np.eye(3).reshape(-1)
        if patch is not None:
            p_int[base] = 1.0
            p_int[base + 1:base + 4] = patch.position_world
    cost = force_ocp.proxy_cost(com, p_int)
    gradient = ca.Function("g", [com], [ca.gradient(cost, com)])
    value = ca.Function("v", [com], [cost])
    rng = np.random.default_rng(3)
    for _ in range(5):
        c = np.array([0.0, 0.0, 0.85]) + rng.normal(size=3) * 0.05
        numeric = _finite_difference_jacobian(lambda v: value(v), c).ravel()
        assert np.allclose(np.asarray(gradient(c)).ravel(), numeric, atol=1e-5)


def _check_common(solution, robot, sequence):
    trajectory = solution.trajectory
    assert solution.converged, solution.status
    assert solution.max_gap <= 1e-6
    assert trajectory.is_finite()
    x0 = initial_state(sequence, robot)
    assert np.allclose(trajectory.com[0], x0[:3], atol=1e-8)
    assert np.allclose(trajectory.com_velocity[0], 0.0, atol=1e-8)
    rest = trajectory.times >= sequence.duration - 1e-6
    assert rest.any()
    assert np.max(np.abs(trajectory.com_velocity[rest])) < 1e-3
    assert np.max(np.abs(trajectory.angular_momentum[rest] / robot.mass)) < 1e-3
    # Newton: m (ddc - g) equals the total contact force at every node
    newton = robot.mass * (trajectory.com_acceleration - GRAVITY) - trajectory.total_force()
    assert np.max(np.abs(newton)) < 1e-6 * robot.mass * G0


def test_force_solution_is_consistent_and_in_the_cones(force_solution, force_ocp, robot, sequence):
    _check_common(force_solution, robot, sequence)
    trajectory, grid = force_solution.trajectory, force_solution.grid
    for k in range(len(grid.times)):
        acting = force_ocp.node_contact_points(sequence, grid, k)
        phase = sequence.phases[grid.phase_of_interval[min(k, force_ocp.intervals - 1)]]
        for name, forces in trajectory.contact_forces.items():
            if name not in acting:
                assert np.all(forces[k] == 0.0)
                continue
            patch = phase.contact(name) or sequence.phases[grid.phase_of_interval[k - 1]].contact(name)
            normal = patch.normal_world
            normal_force = forces[k] @ normal
            tangential = np.linalg.norm(forces[k] - np.outer(normal_force, normal), axis=1)
            assert np.all(tangential <= patch.friction_coefficient * normal_force + 1e-9)
    # Euler: dL/dt equals the torque of the point forces about the CoM
    for k in range(len(grid.times)):
        acting = force_ocp.node_contact_points(sequence, grid, k)
        torque = sum(np.cross(points - trajectory.com[k], trajectory.contact_forces[name][k]).sum(axis=0)
                     for name, points in acting.items())
        assert np.allclose(trajectory.angular_momentum_rate[k], torque, atol=1e-6 * robot.mass * G0)


def test_wrench_solution_is_in_the_cwc_and_distributable(wrench_solution, wrench_ocp, robot, sequence):
    _check_common(wrench_solution, robot, sequence)
    grid = wrench_solution.grid
    weight = robot.mass * G0
    reference = wrench_solution.wrench_reference
    for k in range(len(grid.times)):
        wrench = wrench_solution.control_nodes[k, :6] * weight
        phases = {int(grid.phase_of_interval[i]) for i in (k - 1, k) if 0 <= i < wrench_ocp.intervals}
        for index in phases:
            phase = sequence.phases[index]
            points, normals, mus = wrench_ocp._phase_points(phase)
            # the OCP builds each phase's cone about the phase's mean contact point
            cone = build_quadratic_cwc(points, normals, mus, alpha=0.3,
                                       reference_point=CentroidalOcp.reference_point(phase))
            shift = reference - cone.reference_point
            wrench_about_cone = np.concatenate([wrench[:3], wrench[3:] + np.cross(shift, wrench[:3])])
            assert cone.margin(wrench_about_cone) >= -1e-6 * weight, (k, index)
            assert force_distribution(wrench, points, normals, mus, reference_point=reference) is not None
    for forces in wrench_solution.trajectory.contact_forces.values():
        assert np.all(np.isfinite(forces))


def test_both_controls_find_the_same_shape(force_solution, wrench_solution):
    """Paper Fig. 9: forces and wrench give CoM motions of the same shape."""
    com_forces = force_solution.trajectory.com
    com_wrench = wrench_solution.trajectory.com
    assert np.sqrt(np.mean(np.sum((com_forces - com_wrench) ** 2, axis=1))) < 0.05
    # the resting place is weakly determined (the proxy is flat there)
    assert np.linalg.norm(com_forces[-1] - com_wrench[-1]) < 0.08


def test_non_finite_initial_state_is_rejected(wrench_ocp, sequence):
    with pytest.raises(PlanError) as error:
        wrench_ocp.solve(sequence, x0=np.full(9, np.nan))
    assert error.value.reason == "non_finite"


@pytest.mark.slow
def test_receding_horizon_follows_the_offline_solution(robot, sequence, wrench_solution):
    mpc = RecedingHorizon(robot, OcpSettings(control="wrench"), horizon_s=2.0)
    mpc.set_sequence(sequence)
    executed, time_s, step = [], 0.0, 0.1
    while time_s <= sequence.duration + 1e-9:
        result = mpc.step(time_s)
        assert result.trajectory is not None and result.trajectory.is_finite()
        executed.append(result.trajectory.state_at(time_s).com)
        time_s += step
    executed = np.array(executed)
    offline = np.array([wrench_solution.trajectory.state_at(t).com
                        for t in np.arange(len(executed)) * step])
    assert np.max(np.linalg.norm(executed - offline, axis=1)) < 0.05
    assert np.linalg.norm(executed[-1, :2] - offline[-1, :2]) < 0.03


def test_receding_horizon_reports_failure_without_a_plan(robot, sequence):
    mpc = RecedingHorizon(robot, OcpSettings(control="wrench"), horizon_s=2.0)
    mpc.set_sequence(sequence, x0=np.full(9, np.inf))
    result = mpc.step(0.0)
    assert not result.ok and result.trajectory is None and "not finite" in result.message


@pytest.mark.slow  # 36 s (a gcc build) of make test-quick at load 6 (2026-12-18)
def test_compiled_ocp_is_the_interpreted_one_and_is_cached(robot, sequence, wrench_solution, tmp_path, monkeypatch):
    monkeypatch.setenv("LPG_CACHE_DIR", str(tmp_path))
    compiled = CentroidalOcp(robot, OcpSettings(control="wrench", compiled=True), INTERVALS)
    libraries = sorted(tmp_path.glob("centroidal_ocp_*.so"))
    assert len(libraries) == 1
    solution = compiled.solve(sequence)
    assert solution.converged and solution.iterations == wrench_solution.iterations
    np.testing.assert_allclose(solution.primal, wrench_solution.primal, atol=1e-8)
    rebuilt = CentroidalOcp(robot, OcpSettings(control="wrench", compiled=True), INTERVALS)
    assert sorted(tmp_path.glob("centroidal_ocp_*.so")) == libraries  # same source, same library: no second compile
    assert rebuilt.build_time_s < compiled.build_time_s


def test_compiled_without_a_compiler_is_a_config_error(robot, tmp_path, monkeypatch):
    import centroidal_lpg.ocp.compiled as compiled_module

    monkeypatch.setenv("LPG_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(compiled_module.shutil, "which", lambda name: None)
    with pytest.raises(ConfigError, match="no C compiler"):
        CentroidalOcp(robot, OcpSettings(control="wrench", compiled=True), 4)


def test_default_barrier_depends_on_control_and_solver():
    assert OcpSettings(control="wrench").initial_barrier == 1e-3
    assert OcpSettings(control="forces").initial_barrier == 3e-3
    assert OcpSettings(control="forces", solver="ipopt").initial_barrier == 1e-3
    assert OcpSettings(control="forces", barrier_init=0.1).initial_barrier == 0.1
    for bad in (0.0, -1e-3, float("nan"), "1e-3", True):
        with pytest.raises(ConfigError, match="barrier_init"):
            OcpSettings(barrier_init=bad)


def test_default_warm_solver_and_barrier_depend_on_control_and_solver():
    assert OcpSettings(control="wrench").warm_solver_name == "fatrop"
    assert OcpSettings(control="wrench", solver="ipopt").warm_solver_name == "ipopt"
    assert OcpSettings(control="forces").warm_solver_name == "ipopt"
    assert OcpSettings(control="forces", solver_warm="fatrop").warm_solver_name == "fatrop"
    assert OcpSettings(control="wrench").warm_barrier == 1e-5
    assert OcpSettings(control="forces").warm_barrier == 1e-5
    assert OcpSettings(control="forces", solver_warm="fatrop").warm_barrier == 1e-3
    assert OcpSettings(control="wrench", barrier_init_warm=1e-4).warm_barrier == 1e-4
    for bad in (0.0, -1e-3, float("nan"), "1e-3", True):
        with pytest.raises(ConfigError, match="barrier_init_warm"):
            OcpSettings(barrier_init_warm=bad)
    with pytest.raises(ConfigError, match="solver_warm"):
        OcpSettings(solver_warm="sqp")


def test_cwc_alpha_is_a_number_in_0_1_or_tuned():
    assert OcpSettings(cwc_alpha="tuned").cwc_alpha == "tuned"
    assert OcpSettings(cwc_alpha=1).cwc_alpha == 1
    for bad in (0.0, 1.5, "auto", None, True):
        with pytest.raises(ConfigError, match="cwc_alpha"):
            OcpSettings(cwc_alpha=bad)


def test_weights_are_finite_and_non_negative():
    assert OcpSettings(weight_proxy=0, weight_angular_momentum=10.0).weight_proxy == 0
    for name in ("weight_proxy", "weight_rest", "weight_angular_momentum"):
        for bad in (-1.0, float("nan"), float("inf"), "10", True):
            with pytest.raises(ConfigError, match=name):
                OcpSettings(**{name: bad})


def test_the_dataclass_defaults_are_the_shipped_settings():
    # code builds OcpSettings() directly and from_yaml fills omitted keys with
    # these defaults: they must not silently differ from config/ocp.yaml
    shipped = yaml.safe_load(DEFAULT_PATH.read_text())
    assert set(shipped) == {item.name for item in dataclasses.fields(OcpSettings)}
    assert OcpSettings.from_yaml() == OcpSettings()


def test_a_missing_or_malformed_settings_file_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match="no such file"):
        OcpSettings.from_yaml(tmp_path / "missing.yaml")
    path = tmp_path / "ocp.yaml"
    for text, key in [("control: [wrench", "file"), ("- control: wrench", "file"),
                      ("wieght_proxy: 1.0", "wieght_proxy"), ("weight_proxy: -1.0", "weight_proxy"),
                      ("tolerance: 1e-4", "tolerance"),  # YAML 1.1 reads a float without a dot as a string
                      ("max_iterations: 2.5", "max_iterations"), ("compiled: 1", "compiled"),
                      ("proxy_nodes: Gauss", "proxy_nodes"), ("control: force", "control")]:
        path.write_text(text)
        with pytest.raises(ConfigError) as error:
            OcpSettings.from_yaml(path)
        assert (error.value.path, error.value.key) == (str(path), key), text
    path.write_text("weight_proxy: 3.0")
    assert OcpSettings.from_yaml(path, control="forces") == OcpSettings(weight_proxy=3.0, control="forces")


def test_an_ocp_on_fewer_effectors_is_smaller_with_the_same_optimum(robot, sequence, force_ocp, force_solution):
    """The hands never touch in the flat walk: without their slots, the same
    forces, at the feet's variables only."""
    feet = CentroidalOcp(robot, OcpSettings(control="forces"), INTERVALS, effectors=sequence.effectors)
    assert feet.slot_names == tuple(name for name in force_ocp.slot_names if name in sequence.effectors)
    assert feet.force_size < force_ocp.force_size
    solution = feet.solve(sequence)
    assert solution.converged
    assert np.max(np.abs(solution.trajectory.com - force_solution.trajectory.com)) < 1e-5
    for name in feet.slot_names:
        assert np.max(np.abs(solution.trajectory.contact_forces[name]
                             - force_solution.trajectory.contact_forces[name])) < 1e-3 * robot.mass * G0


def test_an_ocp_rejects_contacts_of_effectors_it_was_not_built_for(robot, sequence):
    left_only = CentroidalOcp(robot, OcpSettings(control="wrench"), 4, effectors=sequence.effectors[:1])
    with pytest.raises(PlanError) as error:
        left_only.solve(sequence)
    assert error.value.reason == "unknown_effector"
    assert sequence.effectors[1] in str(error.value)
    with pytest.raises(ValueError, match="not a non-empty subset"):
        CentroidalOcp(robot, OcpSettings(control="wrench"), 4, effectors=["tail"])


def test_angular_momentum_weight_is_the_trapezoid_of_l_and_lowers_it(robot, sequence):
    """The ||L/m||^2 term (paper's l_x: a state regulariser) is 0 at weight 0; weighted, its value
    is the trapezoid over the shooting nodes and the optimum carries less angular momentum
    (without the max_body_rate bound, which would cap both)."""
    unweighted = CentroidalOcp(robot, OcpSettings(control="wrench", weight_angular_momentum=0.0, max_body_rate=None),
                               INTERVALS).solve(sequence)
    assert unweighted.converged and unweighted.cost_terms["angular_momentum"] == 0.0
    weight = 100.0
    ocp = CentroidalOcp(robot, OcpSettings(control="wrench", weight_angular_momentum=weight, max_body_rate=None),
                        INTERVALS)
    solution = ocp.solve(sequence)
    assert solution.converged
    trajectory = solution.trajectory
    squared = np.sum((trajectory.angular_momentum / trajectory.mass) ** 2, axis=1)
    trapezoid = weight * np.sum(np.diff(trajectory.times) * (squared[:-1] + squared[1:]) / 2)
    assert solution.cost_terms["angular_momentum"] == pytest.approx(trapezoid, rel=1e-9)
    before = np.abs(unweighted.trajectory.angular_momentum).max()
    assert np.abs(trajectory.angular_momentum).max() < 0.8 * before
    _check_common(solution, robot, sequence)
