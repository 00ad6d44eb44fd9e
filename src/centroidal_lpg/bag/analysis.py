"""What a run did, read back from its bag (ROS-free)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .reader import TopicInfo, read_messages, topics

GRAVITY_Z = -9.81
"""[m/s^2], the value the OCP uses (centroidal_lpg.trajectory.GRAVITY)."""


def _stamp(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def _xyz(v) -> np.ndarray:
    return np.array([v.x, v.y, v.z], dtype=float)


@dataclass
class RunSummary:
    """Numbers of one run.

    Attributes:
        bag: Bag folder.
        topics: Every topic with count and rate.
        solve_times_s: Solver time of each lpg tick [s].
        failed_ticks: lpg ticks that fell back to the previous plan.
        plan_ids: plan_id values seen on the outputs.
        com_errors_m: |CoM of the IK motion - reference CoM| per IK step [m].
    """

    bag: Path
    topics: list[TopicInfo]
    solve_times_s: np.ndarray
    failed_ticks: int
    plan_ids: set[int] = field(default_factory=set)
    com_errors_m: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def format(self, title: str = "") -> str:
        """Human-readable summary."""
        lines = [f"== {title}" if title else "=="]
        if len(self.solve_times_s):
            lines.append(f"solve time: median {1e3 * np.median(self.solve_times_s):.2f} ms, "
                         f"p99 {1e3 * np.percentile(self.solve_times_s, 99):.2f} ms, "
                         f"max {1e3 * np.max(self.solve_times_s):.2f} ms over {len(self.solve_times_s)} ticks "
                         f"({self.failed_ticks} fell back)")
        else:
            lines.append("solve time: no lpg tick recorded")
        if len(self.com_errors_m):
            lines.append(f"CoM tracking error (IK vs reference): mean {1e3 * np.mean(self.com_errors_m):.2f} mm, "
                         f"max {1e3 * np.max(self.com_errors_m):.2f} mm over {len(self.com_errors_m)} steps")
        else:
            lines.append("CoM tracking error: n/a (no ik/centroidal_state recorded)")
        lines.append(f"plan ids: {sorted(self.plan_ids)}")
        lines.append("topics:")
        for info in self.topics:
            lines.append(f"  {info.topic:32s} {info.count:6d} msgs {info.rate_hz:8.1f} Hz  {info.type_name}")
        lines.append(f"bag: {self.bag}")
        return "\n".join(lines)


def com_errors(references: list, ik_states: list) -> np.ndarray:
    """Distance between IK and reference CoM at equal stamps [m]."""
    by_stamp = {(m.header.stamp.sec, m.header.stamp.nanosec): _xyz(m.com) for m in references}
    errors = [np.linalg.norm(_xyz(m.com) - by_stamp[key]) for m in ik_states
              if (key := (m.header.stamp.sec, m.header.stamp.nanosec)) in by_stamp]
    return np.array(errors)


def dynamics_residuals(references: list, mass: float) -> np.ndarray:
    """m (c'' - g) - sum of contact forces per reference message [N], shape (N, 3)."""
    gravity = np.array([0.0, 0.0, GRAVITY_Z])
    residuals = []
    for msg in references:
        total = np.zeros(3)
        for contact in msg.contacts:
            for point in contact.points:
                total += _xyz(point.force)
        residuals.append(mass * (_xyz(msg.com_acceleration) - gravity) - total)
    return np.array(residuals).reshape(-1, 3)


def summarize_bag(path: Path | str) -> RunSummary:
    """Solve times, CoM tracking, plan ids and topic counts of a recorded run."""
    path = Path(path)
    messages = read_messages(path, ["/lpg/status", "/centroidal_reference", "/ik/centroidal_state",
                                    "/centroidal_trajectory", "/joint_states"])
    statuses = [m for _, m in messages.get("/lpg/status", []) if m.source == "lpg"]
    solve_times = np.array([m.solve_time for m in statuses])
    references = [m for _, m in messages.get("/centroidal_reference", [])]
    ik_states = [m for _, m in messages.get("/ik/centroidal_state", [])]
    plan_ids = {m.plan_id for m in statuses} | {m.plan_id for m in references} \
        | {m.plan_id for _, m in messages.get("/centroidal_trajectory", [])}
    return RunSummary(path, topics(path), solve_times, sum(m.fallback for m in statuses), plan_ids,
                      com_errors(references, ik_states))
