"""PNG figures of a recorded run (ROS-free, matplotlib Agg).

``python -m centroidal_lpg.bag plot <bag>`` writes one PNG per figure into
``<bag>/plots/`` (or ``--out``):

* ``com_path.png``: CoM path seen from above (reference, IK) with the planned
  contacts, and the reference CoM height over time;
* ``solve_time.png``: histogram of the lpg solve times with median and p99;
* ``contact_forces.png``: per effector, the normal force and the force
  magnitude [N] over time, beside the friction use max |f_t| / (mu f_n) of
  its contact points with the checker's bound 1 - margin (``config/check.yaml``)
  and the OCP's cone 1 - ``friction_margin`` (``config/ocp.yaml``);
* ``ik_tracking.png``: the IK's CoM error [mm] and angular-momentum error
  [kg m^2/s] against ``centroidal_reference``, the values and bounds of the
  ``ik_com`` / ``ik_angular_momentum`` checks (:mod:`.check`);
* ``torque_ratios.png``: |effort| / URDF effort limit of every joint of
  ``joint_states`` per group (legs, arms, torso and head) with the limit 1;
* ``joints.png``: joint positions over time.

Every time axis spans :func:`time_span` (first reference to the last plan's
end, plus :data:`MARGIN_S`), so a served bag's idle minutes are cut, and
marks each plan activation (:func:`plan_switches`) by a labelled vertical line.
The data behind the figures are the functions of this module (tested without
the pixels); the bag is read as :class:`.check.BagData`, so the checker's
plan phases, patches and IK errors are reused as they are.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from .check import (CONFIG_DIR, TOPIC_BASE_POSE, TOPIC_JOINT_STATES, TOPIC_JOINT_TRAJECTORY, TOPIC_REFERENCE,
                    TOPIC_SEQUENCE, TOPIC_STATUS, BagData, Bounds, _joint_indices, _patch, _xyz,
                    friction_ratio, ik_angular_momentum_bound, ik_angular_momentum_errors, ik_com_errors, phases_at,
                    point_forces)

TOPIC_IK_STATE = "/ik/centroidal_state"
SKIPPED_TOPICS = ("/tf", "/markers/", "/robot_description", "/rosout", "/parameter_events", "/clock")
"""Topic prefixes not decoded (display and logging, most of a bag's bytes);
every other topic is, so what the checker's functions read is there."""

MARGIN_S = 0.25
"""Time shown before the first reference and after the last plan's end [s]."""

JOINT_GROUPS = (("legs", ("leg", "HAA", "HFE", "KFE")), ("arms", ("arm", "gripper")),
                ("torso and head", ("torso", "head")))
"""Panels of torque_ratios.png: a joint joins the first group with a key in
its name (TALOS ``leg_left_1_joint``, Solo-12 ``FL_HFE``); others: ``other``."""

DPI = 110


def _stamp(msg: Any) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def read_plot_data(path: Path | str, robot: str | None = None) -> BagData:
    """The bag's topics but :data:`SKIPPED_TOPICS` as a :class:`BagData`
    (robot: the contact_sequence's, else talos, as ``bag check`` takes it)."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    from .reader import read_messages

    path = Path(path)
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        names = sorted({connection.topic for connection in reader.connections})
    messages = read_messages(path, [name for name in names if not name.startswith(SKIPPED_TOPICS)])
    if robot is None:
        sequences = messages.get(TOPIC_SEQUENCE, [])
        robot = sequences[0][1].robot if sequences and sequences[0][1].robot else "talos"
    return BagData(path, messages, {}, robot)  # no types: the joint-limit checks are not run here


# --- plan timeline ----------------------------------------------------------

@dataclass(frozen=True)
class PlanSwitch:
    """A plan becoming the active one.

    Attributes:
        time_s: Stamp of the lpg tick that activated it [s].
        plan_id: The plan.
    """

    time_s: float
    plan_id: int


def plan_switches(bag: BagData) -> list[PlanSwitch]:
    """Where ``active_plan_id`` of the lpg's ticks on ``lpg/status`` changes
    to a plan (the lpg activates a plan at its first tick at or after the
    plan's start); without lpg ticks, where ``plan_id`` changes on
    ``centroidal_reference``."""
    ticks = [(_stamp(m), m.active_plan_id) for m in bag.of(TOPIC_STATUS) if m.source == "lpg"]
    if not ticks:
        ticks = [(_stamp(m), m.plan_id) for m in bag.of(TOPIC_REFERENCE)]
    switches, active = [], 0
    for time_s, plan_id in ticks:
        if plan_id != active and plan_id != 0:
            switches.append(PlanSwitch(time_s, plan_id))
        active = plan_id
    return switches


def plan_end(bag: BagData, plan_id: int) -> float | None:
    """When the plan ends [s]: the last lpg tick's stamp - plan_time +
    plan_duration (a plan the lpg resumed after an outage ends that much
    later), else its contact_sequence stamp + phase durations; None if unknown."""
    ticks = [m for m in bag.of(TOPIC_STATUS) if m.source == "lpg" and m.active_plan_id == plan_id]
    if ticks:
        return _stamp(ticks[-1]) - ticks[-1].plan_time + ticks[-1].plan_duration
    sequences = [m for m in bag.of(TOPIC_SEQUENCE) if m.plan_id == plan_id]
    if sequences:
        return _stamp(sequences[-1]) + sum(phase.duration for phase in sequences[-1].phases)
    return None


def time_span(bag: BagData) -> tuple[float, float]:
    """[first centroidal_reference stamp, end of the last activated plan] [s]
    (the last reference's stamp when the plan's end is unknown).

    Raises:
        ValueError: The bag has no centroidal_reference.
    """
    references = bag.of(TOPIC_REFERENCE)
    if not references:
        raise ValueError(f"{bag.path}: no {TOPIC_REFERENCE}, nothing to plot")
    start = min(_stamp(m) for m in references)
    switches = plan_switches(bag)
    end = plan_end(bag, switches[-1].plan_id) if switches else None
    return start, end if end is not None else max(_stamp(m) for m in references)


# --- contact forces ---------------------------------------------------------

@dataclass(frozen=True)
class EffectorForces:
    """The contact force of one effector at every centroidal_reference stamp.

    Attributes:
        effector: Effector name.
        time_s: Reference stamps [s], shape (N,).
        normal: (sum of its point forces) . its plan patch's normal (world z
            without a patch) [N]; 0 out of contact, shape (N,).
        magnitude: |sum of its point forces| [N], shape (N,).
        friction_use: max over its points of |f_t| / (mu f_n), normal and mu
            of the plan's patch as in the ``friction`` check [-]; NaN out of
            contact or without a plan patch, inf for a pulling point, shape (N,).
    """

    effector: str
    time_s: np.ndarray
    normal: np.ndarray
    magnitude: np.ndarray
    friction_use: np.ndarray


def effector_forces(bag: BagData) -> list[EffectorForces]:
    """:class:`EffectorForces` of every effector that is ever in contact, in
    order of first appearance."""
    references = bag.of(TOPIC_REFERENCE)
    plans = bag.plans()
    effectors = list(dict.fromkeys(c.effector for m in references for c in m.contacts))
    n = len(references)
    normal = {e: np.zeros(n) for e in effectors}
    magnitude = {e: np.zeros(n) for e in effectors}
    use = {e: np.full(n, np.nan) for e in effectors}
    tiny = 1e-9 * bag.weight  # below this a point carries no force [N]
    for k, msg in enumerate(references):
        phases = phases_at(plans.get(msg.plan_id, []), _stamp(msg))
        totals: dict[str, np.ndarray] = {}
        for effector, point, force in point_forces(msg):
            totals[effector] = totals.get(effector, np.zeros(3)) + force
            patch = _patch(phases, effector, point)
            if patch is None:
                continue
            # fmax: NaN (no point yet) loses
            use[effector][k] = np.fmax(use[effector][k], friction_ratio(force, patch, tiny))
        for contact in msg.contacts:
            total = totals.get(contact.effector, np.zeros(3))
            points = [_xyz(p.position) for p in contact.points]
            patch = _patch(phases, contact.effector, np.mean(points, axis=0)) if points else None
            axis = patch.rotation[:, 2] if patch is not None else np.array([0.0, 0.0, 1.0])
            normal[contact.effector][k] = float(total @ axis)
            magnitude[contact.effector][k] = float(np.linalg.norm(total))
    times = np.array([_stamp(m) for m in references])
    return [EffectorForces(e, times, normal[e], magnitude[e], use[e]) for e in effectors]


def friction_limits(check_yaml: Path = CONFIG_DIR / "check.yaml",
                    ocp_yaml: Path = CONFIG_DIR / "ocp.yaml") -> dict[str, float]:
    """Lines of the friction-use panels [-]: the checker's bound 1 - margin,
    and the OCP's cone 1 - friction_margin when ocp.yaml sets one."""
    limits = {"check bound": 1.0 - Bounds.from_yaml(check_yaml).friction_margin}
    if ocp_yaml.is_file():
        margin = (yaml.safe_load(ocp_yaml.read_text()) or {}).get("friction_margin")
        if isinstance(margin, (int, float)) and not isinstance(margin, bool):
            limits["OCP cone"] = 1.0 - float(margin)
    return limits


# --- joint torques ----------------------------------------------------------

@dataclass(frozen=True)
class TorqueRatios:
    """|effort| / URDF effort limit of one joint group over time.

    Attributes:
        group: Group name (:data:`JOINT_GROUPS`).
        joints: Joint names, in joint_states order.
        time_s: Stamps of the joint_states with efforts [s], shape (N,).
        ratio: |effort| / effort limit [-] (NaN for a joint without a
            limit), shape (N, len(joints)).
    """

    group: str
    joints: list[str]
    time_s: np.ndarray
    ratio: np.ndarray


def joint_group(name: str) -> str:
    """The :data:`JOINT_GROUPS` group of a joint, else ``other``."""
    for group, keys in JOINT_GROUPS:
        if any(key in name for key in keys):
            return group
    return "other"


def torque_ratios(bag: BagData) -> list[TorqueRatios]:
    """:class:`TorqueRatios` per group of the joint_states that publish
    efforts (the joints of the first such message), groups in
    :data:`JOINT_GROUPS` order."""
    states = [m for m in bag.of(TOPIC_JOINT_STATES) if len(m.effort)]
    if not states:
        return []
    names = list(states[0].name)
    limits = bag.model.effortLimit[_joint_indices(bag.model, names)[1]]
    efforts = np.abs(np.array([m.effort for m in states], dtype=float))
    ratio = np.divide(efforts, limits, out=np.full_like(efforts, np.nan), where=limits > 0)
    times = np.array([_stamp(m) for m in states])
    out = []
    for group in [g for g, _ in JOINT_GROUPS] + ["other"]:
        columns = [k for k, name in enumerate(names) if joint_group(name) == group]
        if columns:
            out.append(TorqueRatios(group, [names[k] for k in columns], times, ratio[:, columns]))
    return out


# --- figures ----------------------------------------------------------------

@dataclass(frozen=True)
class _Timeline:
    """The trimmed time axis shared by every time plot."""

    start: float
    end: float
    switches: list[PlanSwitch]

    def mask(self, times: np.ndarray) -> np.ndarray:
        """Samples inside the span plus the margin."""
        return (times >= self.start - MARGIN_S) & (times <= self.end + MARGIN_S)

    def x(self, times: np.ndarray) -> np.ndarray:
        """Time since the first reference [s]."""
        return times - self.start

    def decorate(self, ax: Any) -> None:
        """Span limits, a labelled line per plan switch, the time label."""
        ax.set_xlim(-MARGIN_S, self.end - self.start + MARGIN_S)
        for switch in self.switches:
            ax.axvline(switch.time_s - self.start, color="0.4", ls=":", lw=1)
            ax.text(switch.time_s - self.start, 1.0, f" plan {switch.plan_id}", transform=ax.get_xaxis_transform(),
                    va="top", ha="left", fontsize=7, color="0.3")
        ax.set_xlabel("time since the first reference [s]")
        ax.grid(alpha=0.3)


def _save(fig: Any, path: Path, written: list[Path]) -> None:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    written.append(path)


def _com_figure(bag: BagData, line: _Timeline, out: Path, written: list[Path]) -> None:
    import matplotlib.pyplot as plt

    references = bag.of(TOPIC_REFERENCE)
    t = np.array([_stamp(m) for m in references])
    keep = line.mask(t)
    com = np.array([_xyz(m.com) for m in references])[keep]
    fig, (top, side) = plt.subplots(1, 2, figsize=(11, 4))
    top.plot(com[:, 0], com[:, 1], label="reference CoM")
    ik = [m for m in bag.of(TOPIC_IK_STATE) if line.mask(np.array([_stamp(m)]))[0]]
    if ik:
        ik_com = np.array([_xyz(m.com) for m in ik])
        top.plot(ik_com[:, 0], ik_com[:, 1], "--", label="IK CoM")
    for msg in {m.plan_id: m for m in bag.of(TOPIC_SEQUENCE)}.values():
        for phase in msg.phases:
            for contact in phase.contacts:
                top.plot(contact.placement.position.x, contact.placement.position.y, "ks", ms=4)
    top.set(xlabel="x [m]", ylabel="y [m]", title="CoM path (top view), planned contacts as squares")
    top.axis("equal")
    top.legend()
    side.plot(line.x(t[keep]), com[:, 2], label="reference CoM")
    line.decorate(side)
    side.set(ylabel="z [m]", title="CoM height")
    _save(fig, out / "com_path.png", written)


def _solve_time_figure(bag: BagData, line: _Timeline, out: Path, written: list[Path]) -> None:
    import matplotlib.pyplot as plt

    solves = [m for m in bag.of(TOPIC_STATUS) if m.source == "lpg" and line.mask(np.array([_stamp(m)]))[0]]
    if not solves:
        return
    times = 1e3 * np.array([m.solve_time for m in solves])
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.hist(times, bins=40)
    ax.axvline(np.median(times), color="k", ls="--", label=f"median {np.median(times):.1f} ms")
    ax.axvline(np.percentile(times, 99), color="r", ls=":", label=f"p99 {np.percentile(times, 99):.1f} ms")
    ax.set(xlabel="solve time [ms]", ylabel="ticks", title=f"lpg solve time ({len(times)} ticks)")
    ax.legend()
    _save(fig, out / "solve_time.png", written)


def _forces_figure(bag: BagData, line: _Timeline, out: Path, written: list[Path]) -> None:
    import matplotlib.pyplot as plt

    series = effector_forces(bag)
    if not series:
        return
    limits = friction_limits()
    fig, axes = plt.subplots(len(series), 2, figsize=(12, 2.6 * len(series) + 0.6), squeeze=False)
    for (force_ax, use_ax), s in zip(axes, series):
        keep = line.mask(s.time_s)
        x = line.x(s.time_s[keep])
        force_ax.plot(x, s.normal[keep], label="normal force f_n")
        force_ax.plot(x, s.magnitude[keep], ":", color="k", lw=1, label="|f|")
        force_ax.set(ylabel="[N]", title=f"{s.effector}: contact force (0 out of contact)")
        line.decorate(force_ax)
        force_ax.legend(fontsize=7, loc="best")
        use = s.friction_use[keep]
        finite = use[np.isfinite(use)]
        peak = float(np.nanmax(use)) if np.any(~np.isnan(use)) else np.nan
        use_ax.plot(x, use, ".-", ms=2, lw=0.8, label="max |f_t| / (mu f_n) over its points")
        for (name, value), style in zip(limits.items(), (("r", "--"), ("tab:orange", "-."))):
            use_ax.axhline(value, color=style[0], ls=style[1], label=f"{name} {value:.2f}")
        top = max([1.1, *limits.values(), *(finite * 1.05)])
        use_ax.set(ylabel="[-]", ylim=(0, top), title=f"{s.effector}: friction use (max {peak:.2f})")
        line.decorate(use_ax)
        use_ax.legend(fontsize=7, loc="best")
    _save(fig, out / "contact_forces.png", written)


def _ik_figure(bag: BagData, line: _Timeline, out: Path, written: list[Path]) -> None:
    import matplotlib.pyplot as plt

    com, _ = ik_com_errors(bag)
    momentum, _ = ik_angular_momentum_errors(bag)
    if not com and not momentum:
        return
    bounds = Bounds.from_yaml()
    momentum_bound, peak = ik_angular_momentum_bound(bag, bounds)
    fig, (com_ax, momentum_ax) = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    for ax, values, scale, bound, label in (
            (com_ax, com, 1e3, bounds.ik_com, "CoM error [mm]"),
            (momentum_ax, momentum, 1.0, momentum_bound, "angular momentum error [kg m^2/s]")):
        if values:
            t, error = np.array(values).T
            keep = line.mask(t)
            ax.plot(line.x(t[keep]), scale * error[keep], label="|whole body (Pinocchio) - reference|")
            worst = float(scale * error[keep].max(initial=0.0))
            name, unit = label.removesuffix("]").split(" [")
            ax.set_title(f"IK tracking: {name} (max {worst:.3g} {unit})")
        ax.axhline(scale * bound, color="r", ls="--", label=f"bag check bound {scale * bound:.3g}")
        ax.set_ylabel(label)
        ax.set_ylim(bottom=0)
        line.decorate(ax)
        ax.legend(fontsize=7, loc="upper right")
    momentum_ax.text(0.01, 0.95, f"bound = max({bounds.ik_angular_momentum_relative:g} x max |L_ref| = "
                     f"{bounds.ik_angular_momentum_relative * peak:.3g}, {bounds.ik_angular_momentum_absolute:g})",
                     transform=momentum_ax.transAxes, va="top", fontsize=7)
    com_ax.set_xlabel("")
    _save(fig, out / "ik_tracking.png", written)


def _torque_figure(bag: BagData, line: _Timeline, out: Path, written: list[Path]) -> None:
    import matplotlib.pyplot as plt

    groups = torque_ratios(bag)
    if not groups:
        return
    fig, axes = plt.subplots(len(groups), 1, figsize=(12, 2.8 * len(groups) + 0.4), sharex=True, squeeze=False)
    colors = plt.get_cmap("tab20")
    for ax, group in zip(axes[:, 0], groups):
        keep = line.mask(group.time_s)
        for k, name in enumerate(group.joints):
            ax.plot(line.x(group.time_s[keep]), group.ratio[keep, k], lw=0.9, color=colors(k % 20),
                    label=name.removesuffix("_joint"))
        ax.axhline(1.0, color="r", ls="--", label="effort limit")
        worst = np.nanmax(group.ratio[keep], axis=0, initial=0.0)
        ax.set(ylabel="|tau| / limit [-]", ylim=(0, max(1.1, float(worst.max()) * 1.05)),
               title=f"joint torques, {group.group} (max {worst.max():.2f}, {group.joints[int(np.argmax(worst))]})")
        line.decorate(ax)
        ax.legend(fontsize=6, ncol=2, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    for ax in axes[:-1, 0]:
        ax.set_xlabel("")
    _save(fig, out / "torque_ratios.png", written)


def _joints_figure(bag: BagData, line: _Timeline, out: Path, written: list[Path]) -> None:
    import matplotlib.pyplot as plt

    joints = bag.of(TOPIC_JOINT_STATES)
    if not joints:
        return
    t = np.array([_stamp(m) for m in joints])
    keep = line.mask(t)
    q = np.array([m.position for m in joints])[keep]
    fig, ax = plt.subplots(figsize=(12, 5))
    colors = plt.get_cmap("tab20")
    for k, name in enumerate(joints[0].name):
        ax.plot(line.x(t[keep]), q[:, k], lw=0.8, color=colors(k % 20), label=name.removesuffix("_joint"))
    ax.set(ylabel="q [rad or m]", title="joint positions")
    line.decorate(ax)
    ax.legend(fontsize=6, ncol=2, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    _save(fig, out / "joints.png", written)


def plot_bag(path: Path | str, out_dir: Path | str | None = None) -> list[Path]:
    """Write the module's figures (one PNG each) into ``out_dir`` (default
    ``<bag>/plots/``); returns the files written. A figure whose topics are
    absent is skipped.

    Raises:
        ValueError: The bag has no centroidal_reference.
    """
    import matplotlib
    from tqdm import tqdm

    matplotlib.use("Agg")
    path = Path(path)
    out = Path(out_dir) if out_dir else path / "plots"
    out.mkdir(parents=True, exist_ok=True)
    bag = read_plot_data(path)
    line = _Timeline(*time_span(bag), plan_switches(bag))
    written: list[Path] = []
    figures = (_com_figure, _solve_time_figure, _forces_figure, _ik_figure, _torque_figure, _joints_figure)
    # a long bag takes tens of seconds (Pinocchio per IK stamp); disable=None: a bar on a terminal only
    for figure in tqdm(figures, desc="bag plot", unit="figure", disable=None, leave=False):
        figure(bag, line, out, written)
    return written
