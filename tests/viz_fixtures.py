"""Scene bags for the viz tests: the whole-body IK (wb_ik) tracking the
quasi-static reference of a scenario, cut to its first seconds."""

from __future__ import annotations

import functools
from dataclasses import replace
from pathlib import Path

import numpy as np

from centroidal_lpg.trajectory import CentroidalTrajectory
from centroidal_lpg.viz.ik_bag import ik_motion


@functools.lru_cache(maxsize=None)
def scenario_motion(scenario: str, duration: float, dt: float = 0.02):
    """(robot, scenario, times (N,), q (N, nq), reference) for t <= ``duration`` [s]."""
    robot, loaded, times, q, reference = ik_motion(scenario, dt)
    keep = times <= duration + 1e-9
    return robot, loaded, times[keep], q[keep], reference


def reference_slice(reference: CentroidalTrajectory, duration: float) -> CentroidalTrajectory:
    """The knots of ``reference`` up to ``duration`` [s]."""
    keep = reference.times <= duration + 1e-9
    return replace(reference, times=reference.times[keep], com=reference.com[keep],
                   com_velocity=reference.com_velocity[keep], com_acceleration=reference.com_acceleration[keep],
                   angular_momentum=reference.angular_momentum[keep],
                   angular_momentum_rate=reference.angular_momentum_rate[keep],
                   contact_forces={k: v[keep] for k, v in reference.contact_forces.items()})


def write_test_bag(path: Path, scenario: str = "flat_walk", duration: float = 1.5
                   ) -> tuple[Path, np.ndarray, np.ndarray, CentroidalTrajectory]:
    """Write the IK motion's scene bag; returns (bag, times, q, reference)."""
    from centroidal_lpg.viz.bag import write_motion_bag

    robot, loaded, times, q, reference = scenario_motion(scenario, duration)
    write_motion_bag(path, robot, loaded.sequence, times, q, reference, loaded.terrain, max_faces=200)
    return path, times, q, reference
