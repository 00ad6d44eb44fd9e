"""What a learned proxy does to the OCP's motions (``python -m proxy_learning effect``).

The flat walk in receding horizon (as ``python -m centroidal_lpg.run
--scenario flat_walk --rate R`` runs it, open loop, without ROS) and offline,
at given proxy weights: does every tick solve, how high is the CoM, and where
is it seen from the stance sole. Optionally Fig. 11 (Exp. 2 with and without
the log-pdf term). A proxy file other than ``config/proxies/<robot>.yaml``
(e.g. the previous commit's, for a before/after) is handed to the OCP by
substituting its loader while the OCP is built: the committed file is read by
other processes and is never overwritten for a comparison.
"""

from __future__ import annotations

import contextlib
import dataclasses
from pathlib import Path
from typing import Iterator
from unittest import mock

import numpy as np
from tqdm import tqdm

from .proxy import KinematicProxy

SOLES = ("left_sole", "right_sole")
"""TALOS's feet: the stance effectors whose frames the CoM is measured in."""


@contextlib.contextmanager
def ocp_proxy(path: Path | None) -> Iterator[None]:
    """While active, OCPs built use the proxy at ``path`` (None: the committed one)."""
    if path is None:
        yield
        return
    proxy = KinematicProxy.load(path)
    with mock.patch("centroidal_lpg.ocp.problem.load_proxy", lambda robot: proxy):
        yield


def stance_metrics(sequence, times: np.ndarray, com: np.ndarray) -> dict:
    """Where the CoM is relative to the feet, along a path.

    Args:
        sequence: The contact sequence (``ContactSequence``).
        times: Sequence times of the path [s], (N,).
        com: CoM positions in the world [m], (N, 3).

    Returns:
        ``single_support``: mean and min of the CoM in the stance sole's frame
        [m] over the samples with exactly one sole in contact;
        ``double_support_x_m``: mean CoM x relative to the midpoint of both
        soles, in the frame of their mean heading [m]; ``height_m``: mean and
        min of the CoM height above the mean height of the soles in contact [m].
    """
    single, double_x, heights = [], [], []
    for t, c in zip(times, com):
        phase = sequence.phase_at(float(min(t, sequence.duration - 1e-9)))
        soles = [phase.contact(name) for name in SOLES if phase.contact(name) is not None]
        if not soles:
            continue
        heights.append(c[2] - np.mean([s.position_world[2] for s in soles]))
        if len(soles) == 1:
            single.append(soles[0].rotation_world.T @ (c - soles[0].position_world))
        else:
            heading = soles[0].rotation_world[:, 0] + soles[1].rotation_world[:, 0]
            midpoint = 0.5 * (soles[0].position_world + soles[1].position_world)
            double_x.append(float(heading[:2] @ (c - midpoint)[:2] / np.linalg.norm(heading[:2])))
    single = np.array(single).reshape(-1, 3)
    return {
        "single_support": {"samples": len(single), "mean_m": single.mean(axis=0).tolist() if len(single) else None,
                           "min_z_m": float(single[:, 2].min()) if len(single) else None},
        "double_support_x_m": float(np.mean(double_x)) if double_x else None,
        "height_m": {"mean": float(np.mean(heights)), "min": float(np.min(heights))},
    }


def receding_walk(settings, scenario: str = "flat_walk", rate_hz: float = 20.0, horizon_s: float = 2.0,
                  progress: bool = True) -> dict:
    """The scenario in receding horizon, open loop: one tick per 1/rate_hz,
    each from the previous plan's state at the tick.

    Args:
        settings: ``OcpSettings``.
        scenario: Scenario name (``config/scenarios``).
        rate_hz: Planning rate [Hz].
        horizon_s: Horizon [s].
        progress: tqdm bar over ticks.

    Returns:
        Ticks, failed ticks (fallbacks), the worst iteration count and
        :func:`stance_metrics` of the CoM at the tick times.
    """
    from centroidal_lpg.mpc import RecedingHorizon
    from centroidal_lpg.robot import load_robot
    from centroidal_lpg.scenario import load_scenario

    sequence = load_scenario(scenario).sequence
    mpc = RecedingHorizon(load_robot(sequence.robot), settings, horizon_s)
    mpc.set_sequence(sequence)
    times = np.arange(0.0, sequence.duration, 1.0 / rate_hz)
    com, failed, iterations = [], 0, 0
    for t in tqdm(times, desc=f"{scenario} at {rate_hz:g} Hz, w_proxy {settings.weight_proxy:g}", unit="tick",
                  disable=not progress, leave=False):
        result = mpc.step(float(t))
        failed += not result.ok
        iterations = max(iterations, result.iterations)
        com.append(mpc.plan.state_at(float(t)).com)
    return {"ticks": len(times), "failed_ticks": failed, "max_iterations": iterations,
            **stance_metrics(sequence, times, np.array(com))}


def solve_offline(scenario: str, settings):
    """One OCP over the whole scenario from rest, on the grid of the paper's
    experiments (``centroidal_lpg.experiments.timing.solve_scenario``: 10
    intervals per second over the motion + 0.2 s at rest, >= 2 per phase;
    that package is not imported here, it loads the IK's settings)."""
    from centroidal_lpg.ocp import CentroidalOcp
    from centroidal_lpg.robot import load_robot
    from centroidal_lpg.scenario import load_scenario

    sequence = load_scenario(scenario).sequence
    intervals = max(int(round(10.0 * (sequence.duration + 0.2))), 2 * len(sequence.phases) + 2)
    ocp = CentroidalOcp(load_robot(sequence.robot), settings, intervals, effectors=sequence.effectors)
    return sequence, ocp.solve(sequence)


def offline_walk(settings, scenario: str = "flat_walk") -> dict:
    """:func:`solve_offline`: convergence and :func:`stance_metrics` on its knots."""
    sequence, solution = solve_offline(scenario, settings)
    trajectory = solution.trajectory
    return {"converged": bool(solution.converged), "iterations": int(solution.iterations),
            **stance_metrics(sequence, trajectory.times, trajectory.com)}


def last_placements(sequence, times: np.ndarray, effector: str) -> np.ndarray:
    """transform_contact_to_world of ``effector`` at each time: its current
    placement, or the last one while it swings, (N, 4, 4) (identity before
    its first contact)."""
    transforms = np.tile(np.eye(4), (len(times), 1, 1))
    for k, t in enumerate(times):
        for phase in sequence.phases[:sequence.phase_index_at(float(t)) + 1][::-1]:
            patch = phase.contact(effector)
            if patch is not None:
                transforms[k] = patch.transform_contact_to_world
                break
    return transforms


def fig11(path: Path, settings) -> dict:
    """Fig. 11 of the paper (Exp. 2, wrench): CoM in the right-foot frame with
    and without -log p, over the right sole's density (the proxy the OCP was
    built with).

    Returns:
        Whether both solves converged, and the mean and the extreme heights of
        the CoM with the term in the right foot's frame [m].
    """
    import centroidal_lpg.ocp.problem as problem  # its load_proxy: the one ocp_proxy substitutes
    from centroidal_lpg.robot import load_robot

    from .figures import plot_com_in_foot_frame

    wrench = dataclasses.replace(settings, control="wrench")
    sequence, with_term = solve_offline("exp2_stairs", wrench)
    _, without_term = solve_offline("exp2_stairs", dataclasses.replace(wrench, weight_proxy=0.0))
    times = with_term.trajectory.times
    com_without = np.column_stack([np.interp(times, without_term.trajectory.times, c)
                                   for c in without_term.trajectory.com.T])
    transforms = last_placements(sequence, times, "right_sole")
    proxy = problem.load_proxy(load_robot("talos"))
    joints = proxy.metadata.get("sampling", {}).get("joints", {"distribution": "uniform"})
    title = (f"Exp. 2, right sole: proxy learnt with joints {joints['distribution']}"
             + (f", spread {joints['spread_rad']:g} rad" if "spread_rad" in joints else "")
             + f"; w_proxy {settings.weight_proxy:g}")
    plot_com_in_foot_frame(with_term.trajectory.com, com_without, transforms, proxy.effectors["right_sole"],
                           path, title)
    local = np.einsum("nji,nj->ni", transforms[:, :3, :3], with_term.trajectory.com - transforms[:, :3, 3])
    return {"path": str(path), "with_converged": bool(with_term.converged),
            "without_converged": bool(without_term.converged),
            "with_com_in_right_foot_mean_m": local.mean(axis=0).tolist(),
            "with_com_in_right_foot_z_range_m": [float(local[:, 2].min()), float(local[:, 2].max())]}
