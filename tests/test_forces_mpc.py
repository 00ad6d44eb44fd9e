"""The point-force (``forces``) formulation in receding horizon converges on
every tick of the flat walk's first steps, touch-downs included, within its cones.

The ticks run at 100 Hz from the start of the plan to t = 4.2 s, past the
touch-downs where fatrop's warm starts failed (t = 1.41, 3.51, 4.06-4.11 s,
docs/ocp.md), each warm-started from the previous one as on the lpg node.
With fatrop's warm starts (``solver_warm="fatrop"``) the tick at t = 1.41 s
fails here (status 1, 283 iterations with the cold retry).
Speed is measured by tests/benchmarks/bench_forces_mpc.py, not here.
"""

from __future__ import annotations

import numpy as np
import pytest

from centroidal_lpg.dynamics import G0
from centroidal_lpg.mpc import RecedingHorizon
from centroidal_lpg.ocp import OcpSettings

END_S = 4.2
"""End of the ticks [s] (exclusive)."""
TICK_S = 0.01


def _cone_excess(result, sequence, settings: OcpSettings, weight: float) -> float:
    """Largest ||f_t|| - mu_eff f_n [weight units] over a plan's knots and
    contact points (<= 0 inside the friction cones); a point of an effector
    not in contact at its knot must carry nothing: 1e-6 of the weight, bag check's
    ``swing_force`` bound (at weight_angular_momentum 1000 ipopt leaves up to 3e-7 there)."""
    trajectory = result.trajectory
    excess = -np.inf
    for k, phase_index in enumerate(trajectory.knot_phases):
        phase = sequence.phases[int(phase_index)]
        for name, forces in trajectory.contact_forces.items():
            patch = phase.contact(name)
            if patch is None:
                assert np.max(np.abs(forces[k])) <= 1e-6 * weight, (result.time_s, k, name)
                continue
            normal = np.asarray(patch.normal_world)
            normal_force = forces[k] @ normal
            tangential = np.linalg.norm(forces[k] - np.outer(normal_force, normal), axis=1)
            mu = settings.effective_friction(patch.friction_coefficient)
            excess = max(excess, float(np.max(tangential - mu * normal_force)) / weight)
    return excess


@pytest.mark.slow  # 22 s of make test-quick at load 6 (2026-12-18)
def test_forces_converge_on_every_tick_of_the_first_steps(robot, sequence):
    settings = OcpSettings(control="forces")  # warm ticks on ipopt (OcpSettings.warm_solver_name)
    mpc = RecedingHorizon(robot, settings, horizon_s=2.0)
    mpc.set_sequence(sequence)
    weight = robot.mass * G0
    for time_s in np.arange(0.0, END_S, TICK_S):
        result = mpc.step(round(float(time_s), 2))
        assert result.ok and not result.fallback, (result.time_s, result.message)
        assert _cone_excess(result, sequence, settings, weight) <= 1e-6, result.time_s
