"""Shooting grids whose nodes fall on every contact switch.

The OCP has a fixed number of shooting intervals; only their durations
change (they are parameters). Each tick the grid is laid over the window
[t0, t0 + H] so that every phase switch inside the window is a node, and the
intervals are shared among the pieces between switches in proportion to
their lengths (largest remainder), at least one per piece.

Each node gets its phase index here, once (``ShootingGrid.phase_of_node``):
a switch node belongs to the phase that starts there, as
:meth:`~centroidal_lpg.contacts.ContactSequence.phase_index_at` decides for
a time; the trajectories and messages of the pipeline carry these indices.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..contacts import ContactSequence

MIN_PIECE = 1e-3
"""Pieces shorter than this [s] are merged into their neighbour."""


@dataclass(frozen=True)
class ShootingGrid:
    """Node times of a window and what happens on each interval.

    Attributes:
        times: Node times from the start of the sequence [s], shape (N+1,).
        phase_of_interval: Phase index active on each interval, shape (N,).
        at_rest_from: Index of the first node at or after the end of the
            sequence (the robot is at rest from there on), or N+1 if the
            sequence ends after the window.
        last_node_phase: Phase index of the last node, by the same rule as
            the others: the phase that starts there when the window ends on
            a switch (a foot lifting off there carries no force at it), else
            the last interval's.
    """

    times: np.ndarray
    phase_of_interval: np.ndarray
    at_rest_from: int
    last_node_phase: int

    @property
    def phase_of_node(self) -> np.ndarray:
        """Phase index of each node, shape (N+1,): the phase of the interval
        that starts at the node (a switch node belongs to the phase it
        starts), ``last_node_phase`` for the last node."""
        return np.append(self.phase_of_interval, self.last_node_phase)

    @property
    def durations(self) -> np.ndarray:
        """Interval durations [s], shape (N,)."""
        return np.diff(self.times)

    @property
    def intervals(self) -> int:
        """Number of shooting intervals N."""
        return len(self.phase_of_interval)


def _allocate(lengths: np.ndarray, total: int) -> np.ndarray:
    """Integers >= 1 summing to ``total``, proportional to ``lengths``."""
    count = np.ones(len(lengths), dtype=int)
    spare = total - len(lengths)
    if spare > 0:
        share = lengths / lengths.sum() * total - 1.0
        share = np.maximum(share, 0.0)
        if share.sum() > 0:
            share *= spare / share.sum()
        extra = np.floor(share).astype(int)
        remainder = share - extra
        leftover = spare - extra.sum()
        for index in np.argsort(-remainder)[:leftover]:
            extra[index] += 1
        count += extra
    return count


def build_grid(sequence: ContactSequence, t0: float, horizon: float, intervals: int) -> ShootingGrid:
    """Grid of ``intervals`` shooting intervals over [t0, t0 + horizon].

    Times past the end of the sequence belong to its last phase, at rest.

    Raises:
        ValueError: More phase switches inside the window than intervals.
    """
    t_end = t0 + horizon
    ends = sequence.end_times
    cuts = [t0] + [t for t in ends if t0 + MIN_PIECE < t < t_end - MIN_PIECE] + [t_end]
    cuts = np.array(cuts)
    lengths = np.diff(cuts)
    if len(lengths) > intervals:
        raise ValueError(f"{len(lengths)} contact switches in a {horizon:.2f} s window, "
                         f"more than the {intervals} shooting intervals")
    counts = _allocate(lengths, intervals)
    times = [t0]
    for start, length, count in zip(cuts[:-1], lengths, counts):
        times.extend(start + length * np.arange(1, count + 1) / count)
    times = np.array(times)
    times[-1] = t_end
    mids = 0.5 * (times[:-1] + times[1:])
    phase_of_interval = np.array([sequence.phase_index_at(t) for t in mids], dtype=int)
    duration = sequence.duration
    at_rest = np.nonzero(times >= duration - MIN_PIECE)[0]
    at_rest_from = int(at_rest[0]) if len(at_rest) else len(times)
    # the time rule; never a phase before the last interval's (a window ending in a merged piece)
    last_node_phase = max(int(phase_of_interval[-1]), sequence.phase_index_at(float(times[-1])))
    return ShootingGrid(times, phase_of_interval, at_rest_from, last_node_phase)
