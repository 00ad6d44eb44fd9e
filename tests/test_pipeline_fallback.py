"""The lpg node's fallback: the previous solution shifted to the current time."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline_fixtures import lpg_msgs  # noqa: F401  (skips without the built package)

pytest.importorskip("centroidal_lpg.mpc", reason="the receding-horizon module (lead's OCP issue) has not landed")

from centroidal_lpg.nodes.lpg_node import shifted  # noqa: E402
from centroidal_lpg.trajectory import CentroidalTrajectory  # noqa: E402


def random_trajectory(rng: np.random.Generator) -> CentroidalTrajectory:
    times = np.cumsum(rng.uniform(0.05, 0.2, 12))
    n = len(times)
    return CentroidalTrajectory(times, rng.normal(size=(n, 3)), rng.normal(size=(n, 3)), rng.normal(size=(n, 3)),
                                rng.normal(size=(n, 3)), rng.normal(size=(n, 3)),
                                {"left_sole": rng.normal(size=(n, 4, 3))}, 90.0, 3)


def test_shifted_starts_at_the_state_at_t_and_keeps_the_later_knots():
    rng = np.random.default_rng(5)
    for _ in range(20):
        trajectory = random_trajectory(rng)
        t = float(rng.uniform(trajectory.times[0], trajectory.times[-1]))
        out = shifted(trajectory, t)
        state = trajectory.state_at(t)
        assert out.times[0] == pytest.approx(t)
        assert np.allclose(out.com[0], state.com) and np.allclose(out.contact_forces["left_sole"][0],
                                                                   state.contact_forces["left_sole"])
        assert np.all(np.diff(out.times) > 0) and out.is_finite() and out.plan_id == 3
        later = trajectory.times > t + 1e-9
        assert np.allclose(out.times[1:], trajectory.times[later])
        assert np.allclose(out.com_velocity[1:], trajectory.com_velocity[later])


def test_shifted_after_the_end_holds_the_last_knot():
    trajectory = random_trajectory(np.random.default_rng(6))
    out = shifted(trajectory, trajectory.times[-1] + 1.0)
    assert len(out) == 1 and np.allclose(out.com[0], trajectory.com[-1])
