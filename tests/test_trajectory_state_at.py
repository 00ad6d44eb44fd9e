"""CentroidalTrajectory.state_at between knots: the OCP's scheme integrated
(c'' and the contact torque about the origin affine in time), checked
against an independent fine integration of the centroidal dynamics."""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from centroidal_lpg.trajectory import GRAVITY, CentroidalTrajectory

MASS = 90.0


def scheme_trajectory(seed: int, knots: int = 6, h: float = 0.1) -> tuple[CentroidalTrajectory, callable]:
    """Knots integrated from random affine c'' and contact torque W by solve_ivp, and the
    dense solution (t -> c, dc, L)."""
    rng = np.random.default_rng(seed)
    times = h * np.arange(knots)
    acc = rng.normal(0.0, 1.0, (knots, 3))
    torque = rng.normal(0.0, 20.0, (knots, 3))

    def affine(values: np.ndarray, t: float) -> np.ndarray:
        return np.array([np.interp(t, times, values[:, i]) for i in range(3)])

    def rhs(t: float, x: np.ndarray) -> np.ndarray:
        c, v = x[:3], x[3:6]
        a = affine(acc, t)
        rate = affine(torque, t) + MASS * np.cross(c, GRAVITY) - MASS * np.cross(c, a)  # dL_G/dt
        return np.concatenate([v, a, rate])

    x0 = np.concatenate([[0.1, -0.05, 0.9], rng.normal(0.0, 0.2, 3), rng.normal(0.0, 1.0, 3)])
    solution = solve_ivp(rhs, (times[0], times[-1]), x0, method="DOP853", rtol=1e-12, atol=1e-12,
                         dense_output=True, t_eval=times)
    states = solution.y.T
    rates = np.array([rhs(t, x)[6:] for t, x in zip(times, states)])
    trajectory = CentroidalTrajectory(times, states[:, :3], states[:, 3:6], acc, states[:, 6:], rates, {}, MASS)
    return trajectory, solution.sol


def test_between_knots_the_state_is_the_dynamics_integral():
    for seed in range(5):
        trajectory, dense = scheme_trajectory(seed)
        for t in np.random.default_rng(100 + seed).uniform(0.0, trajectory.times[-1], 20):
            state = trajectory.state_at(float(t))
            expected = dense(t)
            np.testing.assert_allclose(state.com, expected[:3], atol=1e-9)
            np.testing.assert_allclose(state.com_velocity, expected[3:6], atol=1e-9)
            np.testing.assert_allclose(state.angular_momentum, expected[6:], atol=1e-8)


def test_the_state_is_differentiable_consistently_with_its_rates():
    trajectory, _ = scheme_trajectory(7)
    h = 1e-5
    for t in (0.03, 0.17, 0.26, 0.44):
        before, now, after = (trajectory.state_at(t + d) for d in (-h, 0.0, h))
        np.testing.assert_allclose((after.com - before.com) / (2 * h), now.com_velocity, atol=1e-7)
        np.testing.assert_allclose((after.com_velocity - before.com_velocity) / (2 * h), now.com_acceleration,
                                   atol=1e-6)
        np.testing.assert_allclose((after.angular_momentum - before.angular_momentum) / (2 * h),
                                   now.angular_momentum_rate, atol=1e-5)


def test_knots_that_are_not_the_scheme_keep_the_interpolation_and_are_reproduced():
    trajectory, _ = scheme_trajectory(3)
    velocity = trajectory.com_velocity.copy()
    velocity[2] += 0.05  # knot 2 is no longer knot 1 integrated: intervals 1 and 2 interpolate
    edited = CentroidalTrajectory(trajectory.times, trajectory.com, velocity, trajectory.com_acceleration,
                                  trajectory.angular_momentum, trajectory.angular_momentum_rate, {}, MASS)
    for k, t in enumerate(edited.times):
        np.testing.assert_allclose(edited.state_at(float(t)).com_velocity, velocity[k], atol=1e-12)
    middle = 0.5 * (edited.times[1] + edited.times[2])
    np.testing.assert_allclose(edited.state_at(middle).com_velocity, 0.5 * (velocity[1] + velocity[2]), atol=1e-12)
    # an untouched interval still integrates
    t = 0.5 * (edited.times[3] + edited.times[4])
    np.testing.assert_allclose(edited.state_at(t).com_velocity, trajectory.state_at(t).com_velocity, atol=1e-12)
