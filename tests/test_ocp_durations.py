"""Optimised phase durations (OcpSettings.duration_bounds, paper eq. 20 Delta t_s)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from test_ocp import _finite_difference_jacobian, _random_stage_point, _rk4_reference

from centroidal_lpg.dynamics import G0, GRAVITY
from centroidal_lpg.exceptions import ConfigError
from centroidal_lpg.mpc import RecedingHorizon
from centroidal_lpg.ocp import CentroidalOcp, OcpSettings, initial_state

INTERVALS = 40
BOUNDS = (0.7, 1.5)


@pytest.fixture(scope="module")
def fixed(robot, sequence):
    return CentroidalOcp(robot, OcpSettings(control="wrench"), INTERVALS).solve(sequence)


def _solve(robot, sequence, bounds, keep_total=False):
    settings = OcpSettings(control="wrench", duration_bounds=bounds, keep_total_duration=keep_total)
    ocp = CentroidalOcp(robot, settings, INTERVALS)
    return ocp, ocp.solve(sequence)


@pytest.fixture(scope="module")
def free(robot, sequence):
    return _solve(robot, sequence, BOUNDS)


@pytest.fixture(scope="module")
def redistributed(robot, sequence):
    return _solve(robot, sequence, BOUNDS, keep_total=True)


@pytest.mark.parametrize("control", ["forces", "wrench"])
def test_stage_with_a_time_scale_is_the_stage_of_the_scaled_interval(robot, control):
    """The stage at scale s is the fixed-duration stage at h = s h_nominal, and
    its derivatives w.r.t. (X, U), the scale and its jump included, match
    finite differences."""
    scaled = CentroidalOcp(robot, OcpSettings(control=control, duration_bounds=BOUNDS,
                                              keep_total_duration=True), 4)
    plain = CentroidalOcp(robot, OcpSettings(control=control), 4)
    X_sym, U_sym = ca.SX.sym("X", scaled.stage_state_size), ca.SX.sym("U", scaled.control_size)
    rng = np.random.default_rng(4)
    for _ in range(3):
        X, U, p_int = _random_stage_point(plain, rng)
        scale, gained, jump = rng.uniform(*BOUNDS), rng.normal() * 0.1, rng.normal() * 0.2
        X_s, U_s = np.concatenate([X, [scale, gained]]), np.concatenate([U, [jump]])
        p_s = np.concatenate([p_int, [1.0, 1.0]])  # a phase's interval ending on a switch
        x_next, terms = (np.asarray(v).ravel() for v in scaled.stage(X_s, U_s, p_s))
        p_h = p_int.copy()
        p_h[0] *= scale
        x_plain, terms_plain = (np.asarray(v).ravel() for v in plain.stage(X, U, p_h))
        np.testing.assert_allclose(x_next[:15], x_plain, rtol=1e-12, atol=1e-12)
        assert x_next[15] == pytest.approx(scale + jump)
        assert x_next[16] == pytest.approx(gained + (scale - 1) * p_int[0])
        np.testing.assert_allclose(terms, terms_plain, rtol=1e-12, atol=1e-14)
        for flags in ([1.0, 1.0], [1.0, 0.0], [0.0, 0.0]):
            p_s[-2:] = flags
            out = scaled.stage(X_sym, U_sym, p_s)
            stacked = ca.vertcat(out[0], out[1])
            jacobian = ca.Function("j", [X_sym, U_sym], [ca.jacobian(stacked, ca.vertcat(X_sym, U_sym))])
            value = ca.Function("v", [X_sym, U_sym], [stacked])
            split = scaled.stage_state_size
            analytic = np.asarray(jacobian(X_s, U_s))
            numeric = _finite_difference_jacobian(lambda v: value(v[:split], v[split:]), np.concatenate([X_s, U_s]))
            assert np.max(np.abs(analytic - numeric)) < 1e-5 * max(1.0, np.max(np.abs(analytic)))


def _check_retimed(ocp, solution, robot, nominal):
    """Bounds, one scale per phase, x0, rest and the dynamics on the optimised grid."""
    assert solution.converged, solution.status
    assert solution.max_gap <= 1e-6
    retimed, grid, trajectory = solution.sequence, solution.grid, solution.trajectory
    low, high = ocp.settings.duration_bounds
    for new, old in zip(retimed.phases, nominal.phases):
        assert low * old.duration - 1e-6 <= new.duration <= high * old.duration + 1e-6
    # each phase's intervals share one scale: its duration is the sum of theirs
    ends = np.cumsum([p.duration for p in retimed.phases])
    assert all(np.min(np.abs(grid.times - t)) < 1e-9 for t in ends)
    np.testing.assert_array_equal(trajectory.times, grid.times)
    assert grid.times[-1] == pytest.approx(retimed.duration + 0.2)  # the rest tail keeps its 0.2 s
    np.testing.assert_allclose(trajectory.com[0], initial_state(nominal, robot)[:3], atol=1e-8)
    rest = trajectory.times >= retimed.duration - 1e-6
    assert rest.sum() >= 2
    assert np.max(np.abs(trajectory.com_velocity[rest])) < 1e-3
    assert np.max(np.abs(trajectory.angular_momentum[rest] / robot.mass)) < 1e-3
    newton = robot.mass * (trajectory.com_acceleration - GRAVITY) - trajectory.total_force()
    assert np.max(np.abs(newton)) < 1e-6 * robot.mass * G0
    # Newton-Euler integrated by a fine RK4 over each optimised interval lands on the next node
    state = np.hstack([trajectory.com, trajectory.com_velocity, trajectory.angular_momentum / robot.mass])
    wrench = solution.control_nodes[:, :6]
    for k, h in enumerate(np.diff(grid.times)):
        reached = _rk4_reference(state[k], wrench[k], wrench[k + 1], solution.wrench_reference, h, steps=100)
        assert np.max(np.abs(reached - state[k + 1])) < 1e-6, k


def test_free_durations_lower_the_cost_within_bounds(free, fixed, robot, sequence):
    ocp, solution = free
    _check_retimed(ocp, solution, robot, sequence)
    assert solution.cost < fixed.cost - 1.0
    assert solution.sequence.duration > sequence.duration + 1.0


def test_redistributed_durations_keep_the_total(redistributed, fixed, robot, sequence):
    ocp, solution = redistributed
    _check_retimed(ocp, solution, robot, sequence)
    assert solution.sequence.duration == pytest.approx(sequence.duration, abs=1e-6)
    assert solution.cost < fixed.cost - 0.5
    changed = [abs(new.duration - old.duration) > 0.05 for new, old in zip(solution.sequence.phases, sequence.phases)]
    assert sum(changed) >= 2


@pytest.mark.slow  # 12 s of make test-quick at load 6 (2026-12-18)
def test_unit_bounds_reproduce_the_fixed_durations(robot, sequence, fixed):
    """Bounds (1, 1) pin every time scale to 1: the fixed-duration problem
    with pinned extra variables, so the same optimum. The iterates differ
    from the start (the solvers' least-squares initial multipliers cover the
    scales' rows too; from zero multipliers, ipopt's iterates agree to 4e-12),
    so at the default tolerance (1e-4) both stop within it but apart (CoM
    1.3e-7 m; iteration counts may differ): compared tightly at 1e-8."""
    ocp, solution = _solve(robot, sequence, (1.0, 1.0))
    assert solution.converged
    assert solution.cost == pytest.approx(fixed.cost, rel=1e-8)
    np.testing.assert_allclose(solution.trajectory.times, fixed.trajectory.times, atol=1e-12)
    np.testing.assert_allclose(solution.primal[ocp.scale_index], 1.0, atol=1e-12)
    tight = dict(control="wrench", tolerance=1e-8)
    reference = CentroidalOcp(robot, OcpSettings(**tight), INTERVALS).solve(sequence)
    pinned = CentroidalOcp(robot, OcpSettings(duration_bounds=(1.0, 1.0), **tight), INTERVALS).solve(sequence)
    assert reference.converged and pinned.converged
    assert pinned.cost == pytest.approx(reference.cost, rel=1e-11)
    for name in ("com", "com_velocity", "angular_momentum"):
        np.testing.assert_allclose(getattr(pinned.trajectory, name), getattr(reference.trajectory, name), atol=1e-9)
    for name, forces in reference.trajectory.contact_forces.items():
        np.testing.assert_allclose(pinned.trajectory.contact_forces[name], forces, atol=1e-6)  # [N]


def test_duration_settings_are_checked(robot):
    with pytest.raises(ConfigError, match="duration_bounds"):
        OcpSettings(duration_bounds=(1.5, 0.7))
    with pytest.raises(ConfigError, match="keep_total_duration"):
        OcpSettings(keep_total_duration=True)
    assert OcpSettings(duration_bounds=[0.8, 1.2]).duration_bounds == (0.8, 1.2)
    with pytest.raises(ConfigError, match="receding horizon"):
        RecedingHorizon(robot, OcpSettings(control="wrench", duration_bounds=BOUNDS))
