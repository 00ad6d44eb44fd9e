"""Watching a periodic stream (ticks, references) for stalls and a missed rate, ROS-free."""

from __future__ import annotations

import collections

STALE_PERIODS = 3.0
"""A gap of more than this many periods is a stall [-]."""

RATE_TOLERANCE = 0.9
"""A window delivering less than this fraction of the rate misses it [-]."""

REPORT_PERIOD_S = 1.0
"""Stalls are said at most once per this period (the count and the longest since) [s]."""


class RateMonitor:
    """Times of a stream's events, and what is wrong with them.

    Args:
        rate_hz: Expected rate [Hz].
        window_s: Window of the delivered rate [s].
    """

    def __init__(self, rate_hz: float, window_s: float = 1.0) -> None:
        if not rate_hz > 0:
            raise ValueError(f"rate must be > 0 Hz, got {rate_hz}")
        self.rate_hz = float(rate_hz)
        self.window_s = float(window_s)
        self._times: collections.deque[float] = collections.deque()
        self._window_start: float | None = None
        self._stall_reported_s = -float("inf")
        self._stalls = 0
        self._longest = 0.0
        self.stale_reported = False

    def gap(self, time_s: float) -> float:
        """Time since the newest event [s] (0 before any)."""
        return 0.0 if not self._times else time_s - self._times[-1]

    def is_stale(self, time_s: float) -> bool:
        """More than STALE_PERIODS periods since the newest event."""
        return bool(self._times) and self.gap(time_s) > STALE_PERIODS / self.rate_hz

    def event(self, time_s: float) -> list[str]:
        """Record one event at ``time_s`` [s]; returns what was wrong (for a status).

        Stalls (gaps of more than STALE_PERIODS before an event) are said at
        most once per REPORT_PERIOD_S, with how many and the longest; the
        delivered rate once per window, when below RATE_TOLERANCE of the rate.
        """
        problems = []
        if self.is_stale(time_s):
            self._stalls += 1
            self._longest = max(self._longest, self.gap(time_s))
            if time_s - self._stall_reported_s >= REPORT_PERIOD_S:
                problems.append(f"stalled: {self._stalls} gap(s) of more than {STALE_PERIODS:g} periods at "
                                f"{self.rate_hz:g} Hz, the longest {self._longest:.2f} s")
                self._stall_reported_s, self._stalls, self._longest = time_s, 0, 0.0
            if self.gap(time_s) > self.window_s:
                self._times.clear()
                self._window_start = None  # a long stall is not a rate: start a new window
        self.stale_reported = False
        self._times.append(time_s)
        if self._window_start is None:
            self._window_start = time_s
        elif time_s - self._window_start >= self.window_s:
            while self._times and self._times[0] < time_s - self.window_s:
                self._times.popleft()
            delivered = (len(self._times) - 1) / (self._times[-1] - self._times[0]) if len(self._times) > 1 else 0.0
            if delivered < RATE_TOLERANCE * self.rate_hz:
                problems.append(f"rate missed: {delivered:.1f} Hz delivered of {self.rate_hz:g} Hz "
                                f"over the last {self.window_s:g} s")
            self._window_start = time_s
        return problems
