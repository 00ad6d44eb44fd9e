"""PNG plots of a recorded run (ROS-free, matplotlib Agg)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .reader import read_messages


def _t(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def _xyz(v) -> np.ndarray:
    return np.array([v.x, v.y, v.z], dtype=float)


def friction_margins(references: list, sequences: list) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per contact point and reference: time [s], tangential force norm [N]
    and its limit mu * f_n [N], mu taken from the plan's patch."""
    mu = {}
    for msg in sequences:
        for phase in msg.phases:
            for contact in phase.contacts:
                mu[(msg.plan_id, contact.effector)] = contact.friction_coefficient
    times, tangential, limits = [], [], []
    for msg in references:
        for contact in msg.contacts:
            coefficient = mu.get((msg.plan_id, contact.effector), np.nan)
            # normal of the patch: the plane through its points (flat sole) or world z (point)
            for point in contact.points:
                force = _xyz(point.force)
                normal = np.array([0.0, 0.0, 1.0])
                f_n = float(force @ normal)
                times.append(_t(msg))
                tangential.append(float(np.linalg.norm(force - f_n * normal)))
                limits.append(coefficient * f_n)
    return np.array(times), np.array(tangential), np.array(limits)


def plot_bag(path: Path | str, out_dir: Path | str | None = None) -> list[Path]:
    """Write com_path.png, solve_time.png, contact_forces.png, joints.png;
    returns the files written (a plot whose topic is absent is skipped)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    out_dir = Path(out_dir) if out_dir else path / "plots"
    out_dir.mkdir(parents=True, exist_ok=True)
    data = read_messages(path, ["/centroidal_reference", "/lpg/status", "/contact_sequence", "/joint_states",
                                "/ik/centroidal_state"])
    references = [m for _, m in data.get("/centroidal_reference", [])]
    written = []
    if references:
        com = np.array([_xyz(m.com) for m in references])
        t = np.array([_t(m) for m in references])
        fig, (top, side) = plt.subplots(1, 2, figsize=(11, 4))
        top.plot(com[:, 0], com[:, 1], label="reference CoM")
        ik = [m for _, m in data.get("/ik/centroidal_state", [])]
        if ik:
            ik_com = np.array([_xyz(m.com) for m in ik])
            top.plot(ik_com[:, 0], ik_com[:, 1], "--", label="IK CoM")
        for msg in {m.plan_id: m for _, m in data.get("/contact_sequence", [])}.values():
            for phase in msg.phases:
                for contact in phase.contacts:
                    top.plot(contact.placement.position.x, contact.placement.position.y, "ks", ms=4)
        top.set(xlabel="x [m]", ylabel="y [m]", title="CoM path (top view), contacts as squares")
        top.axis("equal")
        top.legend()
        side.plot(t - t[0], com[:, 2])
        side.set(xlabel="t [s]", ylabel="z [m]", title="CoM height")
        fig.tight_layout()
        written.append(out_dir / "com_path.png")
        fig.savefig(written[-1], dpi=110)
        plt.close(fig)
    solves = [m for _, m in data.get("/lpg/status", []) if m.source == "lpg"]
    if solves:
        times = 1e3 * np.array([m.solve_time for m in solves])
        fig, ax = plt.subplots(figsize=(6, 4))
        ax.hist(times, bins=40)
        ax.axvline(np.median(times), color="k", ls="--", label=f"median {np.median(times):.1f} ms")
        ax.axvline(np.percentile(times, 99), color="r", ls=":", label=f"p99 {np.percentile(times, 99):.1f} ms")
        ax.set(xlabel="solve time [ms]", ylabel="ticks", title=f"lpg solve time ({len(times)} ticks)")
        ax.legend()
        fig.tight_layout()
        written.append(out_dir / "solve_time.png")
        fig.savefig(written[-1], dpi=110)
        plt.close(fig)
    if references:
        t, tangential, limit = friction_margins(references, [m for _, m in data.get("/contact_sequence", [])])
        fig, ax = plt.subplots(figsize=(8, 4))
        ratio = np.divide(tangential, limit, out=np.full_like(tangential, np.nan), where=limit > 1e-9)
        ax.plot(t - t.min(), ratio, ".", ms=3, label="|f_t| / (mu f_n) per contact point")
        ax.axhline(1.0, color="r", ls="--", label="friction limit")
        ax.set(xlabel="t [s]", ylabel="[-]", ylim=(0, max(1.2, float(np.nanmax(ratio, initial=0)) * 1.05)),
               title=f"friction use (max {np.nanmax(ratio, initial=0):.2f}; > 1 leaves the cone)")
        ax.legend()
        fig.tight_layout()
        written.append(out_dir / "contact_forces.png")
        fig.savefig(written[-1], dpi=110)
        plt.close(fig)
    joints = [m for _, m in data.get("/joint_states", [])]
    if joints:
        t = np.array([_t(m) for m in joints])
        q = np.array([m.position for m in joints])
        fig, ax = plt.subplots(figsize=(9, 5))
        for k, name in enumerate(joints[0].name):
            ax.plot(t - t[0], q[:, k], lw=0.8, label=name)
        ax.set(xlabel="t [s]", ylabel="q [rad]", title="joint trajectories")
        ax.legend(fontsize=5, ncol=3)
        fig.tight_layout()
        written.append(out_dir / "joints.png")
        fig.savefig(written[-1], dpi=110)
        plt.close(fig)
    return written
