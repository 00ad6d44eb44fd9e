"""The lpg node's fallback past the end of the previous plan holds its last
knot at the tick's time (finite, dynamics-consistent, correctly stamped)."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline_fixtures import lpg_msgs  # noqa: F401  (skips without the built package)

from centroidal_lpg.nodes.lpg_node import held  # noqa: E402
from centroidal_lpg.trajectory import CentroidalTrajectory  # noqa: E402


def test_held_keeps_the_last_knot_at_the_tick_time():
    rng = np.random.default_rng(5)
    n = 6
    trajectory = CentroidalTrajectory(np.linspace(0, 1, n), rng.normal(size=(n, 3)), rng.normal(size=(n, 3)),
                                      rng.normal(size=(n, 3)), rng.normal(size=(n, 3)), rng.normal(size=(n, 3)),
                                      {"left_sole": rng.normal(size=(n, 4, 3))}, 90.0, 4)
    out = held(trajectory, 1.7, 0.1)
    assert np.allclose(out.times, [1.7, 1.8]) and out.plan_id == 4 and out.is_finite()
    state = out.state_at(1.7)
    assert state.time == pytest.approx(1.7)
    assert np.allclose(state.com, trajectory.com[-1]) and np.allclose(state.com_acceleration,
                                                                      trajectory.com_acceleration[-1])
    assert np.allclose(state.contact_forces["left_sole"], trajectory.contact_forces["left_sole"][-1])
