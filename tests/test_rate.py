"""RateMonitor: stalls and a missed rate said, bounded in number; a kept rate says nothing."""

from __future__ import annotations

import pytest

from centroidal_lpg.rate import RateMonitor


def test_a_kept_rate_says_nothing():
    monitor = RateMonitor(100.0)
    assert [p for k in range(500) for p in monitor.event(k * 0.01)] == []


def test_a_stall_is_said_once_with_its_length():
    monitor = RateMonitor(100.0)
    said = [p for k in range(50) for p in monitor.event(k * 0.01)]
    said += monitor.event(0.49 + 3.0)  # a 3 s outage
    said += [p for k in range(1, 50) for p in monitor.event(3.49 + k * 0.01)]
    assert len(said) == 1 and said[0].startswith("stalled") and "3.00 s" in said[0]


def test_a_missed_rate_is_said_once_a_window_and_stalls_once_a_second():
    monitor = RateMonitor(100.0)
    said = [p for k in range(1, 301) for p in monitor.event(k * 0.068)]  # 14.7 Hz for 20 s
    rates = [p for p in said if p.startswith("rate missed")]
    stalls = [p for p in said if p.startswith("stalled")]
    assert 18 <= len(rates) <= 21 and all("14.7 Hz" in p for p in rates)
    assert 18 <= len(stalls) <= 21


def test_staleness_between_events():
    monitor = RateMonitor(10.0)
    assert not monitor.is_stale(5.0)  # nothing yet: no stream to be stale
    monitor.event(1.0)
    assert not monitor.is_stale(1.29) and monitor.is_stale(1.31)
    assert monitor.gap(1.5) == pytest.approx(0.5)
    with pytest.raises(ValueError):
        RateMonitor(0.0)
