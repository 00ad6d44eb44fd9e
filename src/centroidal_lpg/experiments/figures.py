"""Fig. 9 (forces against wrench on Exp. 1), Fig. 10 (time per iteration
against phases), Fig. 11 (CoM in the right-foot frame with and without
the log-pdf term, Exp. 2) and the distributions behind Table II."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..contacts import ContactSequence
from .debris import RANGES
from .debris_run import FORMULATIONS


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_fig9(solution_forces, solution_wrench, path: Path) -> Path:
    """CoM x, y, z [m] and angular momentum [kg m^2/s] of the two controls on Exp. 1."""
    plt = _pyplot()
    fig, axes = plt.subplots(2, 3, figsize=(13, 6), sharex=True)
    for label, solution, style in (("forces u_f", solution_forces, "-"), ("wrench u_c", solution_wrench, "--")):
        trajectory = solution.trajectory
        for axis in range(3):
            axes[0, axis].plot(trajectory.times, trajectory.com[:, axis], style, label=label)
            axes[1, axis].plot(trajectory.times, trajectory.angular_momentum[:, axis], style, label=label)
    for axis, name in enumerate("xyz"):
        axes[0, axis].set_title(f"CoM {name} [m]")
        axes[1, axis].set_title(f"L{name} [kg m^2/s]")
        axes[1, axis].set_xlabel("time [s]")
    axes[0, 0].legend()
    fig.suptitle("Fig. 9: Exp. 1 (0.9 m strides), contact forces vs centroidal wrench as control")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_fig10(rows: list[dict[str, Any]], path: Path) -> Path:
    """Time per iteration [ms] against the number of contact phases."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for control, label in (("wrench", "reduced (wrench u_c)"), ("forces", "full (forces u_f)")):
        points = sorted((r["phases"], r["per_iteration_s"] * 1e3) for r in rows if r["control"] == control)
        if points:
            ax.plot(*zip(*points), "o-", label=label)
    ax.set_xlabel("number of contact phases")
    ax.set_ylabel("time per iteration [ms]")
    ax.set_title("Fig. 10: time per iteration against phases (flat walks, 10 intervals/s)")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _cdf(ax, values: list[float], total: int, style: str, color: str, label: str) -> None:
    """Empirical CDF of ``values`` as a share of ``total`` (missing values never reach 1)."""
    ax.step(np.sort(values), np.arange(1, len(values) + 1) / total, style, color=color, where="post", label=label)


def plot_table2(records: list[dict[str, Any]], path: Path, com_rms_max: float) -> Path:
    """Distributions behind Table II's rates, per set and formulation.

    Left: solve time [s] of the OCP successes (empirical CDF). Right: the
    IK's CoM RMS error [mm] on them, with the feasibility threshold.

    Args:
        records: Debris records (``debris_run`` JSON lines) of one config.
        path: PNG to write.
        com_rms_max: The IK's CoM RMS threshold [m] (config/ik.yaml).
    """
    plt = _pyplot()
    fig, (times_ax, com_ax) = plt.subplots(1, 2, figsize=(12, 4.5))
    for formulation, color in zip(FORMULATIONS, ("tab:blue", "tab:orange", "tab:green")):
        for debris_set, style in zip(RANGES, ("-", "--")):
            solved = [r["results"][formulation] for r in records
                      if r["set"] == debris_set and r["results"].get(formulation, {}).get("ocp_success")]
            if not solved:
                continue
            label = f"{formulation} {debris_set} (n = {len(solved)})"
            _cdf(times_ax, [x["solve_s"] for x in solved], len(solved), style, color, label)
            _cdf(com_ax, [1e3 * x["ik_com_rms_m"] for x in solved if x.get("ik_com_rms_m") is not None],
                 len(solved), style, color, label)
    com_ax.axvline(1e3 * com_rms_max, color="k", lw=1)
    com_ax.text(1e3 * com_rms_max, 0.5, "IK threshold ", rotation=90, va="center", ha="right")
    times_ax.set_xscale("log")
    times_ax.set_xticks([1, 2, 5, 10, 20, 50, 100], labels=["1", "2", "5", "10", "20", "50", "100"])
    times_ax.minorticks_off()
    times_ax.set_xlabel("OCP solve time [s] (log)")
    com_ax.set_xlabel("IK CoM RMS error [mm]")
    for ax in (times_ax, com_ax):
        ax.set_ylabel("share of the OCP successes")
        ax.grid(alpha=0.3)
    times_ax.legend(fontsize=8)
    fig.suptitle(f"Table II: debris crossings ({len(records)} records)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def foot_transforms(sequence: ContactSequence, times: np.ndarray, effector: str) -> np.ndarray:
    """transform_foot_to_world at each time: the effector's current or last placement, (N, 4, 4)."""
    transforms = np.zeros((len(times), 4, 4))
    last = None
    for k, t in enumerate(times):
        index = sequence.phase_index_at(float(t))
        for phase in sequence.phases[:index + 1][::-1]:
            patch = phase.contact(effector)
            if patch is not None:
                last = patch
                break
        transforms[k] = last.transform_contact_to_world if last is not None else np.eye(4)
    return transforms


def plot_fig11(robot, sequence: ContactSequence, solution_with, solution_without, path: Path) -> Path:
    """CoM in the right-foot frame over the right foot's learned density."""
    from proxy_learning.figures import plot_com_in_foot_frame

    from ..ocp.proxy_term import load_proxy

    proxy = load_proxy(robot)
    times = solution_with.trajectory.times
    com_without = np.column_stack([np.interp(times, solution_without.trajectory.times, c)
                                   for c in solution_without.trajectory.com.T])
    transforms = foot_transforms(sequence, times, "right_sole")
    return plot_com_in_foot_frame(solution_with.trajectory.com, com_without, transforms,
                                  proxy.effectors["right_sole"], path)
