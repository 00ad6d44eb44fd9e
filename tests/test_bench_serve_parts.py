"""The soak benchmark's own parts (tests/benchmarks/bench_serve.py): answer
counting, RSS growth, tick statistics, the verdict, and its plans as the
contact_sequence node answers them."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent / "benchmarks"))
import bench_serve as bench  # noqa: E402


def test_answers_are_counted_per_plan_and_the_first_one_is_the_outcome():
    sent = {1: "in_place", 2: "nan_position", 3: "forward_back", 4: "upside_down"}
    answers = [(1, 0, "accepted"), (2, 2, "non_finite"), (2, 2, "non_finite"), (99, 0, "accepted"),
               (3, 1, "superseded"), (3, 0, "accepted")]
    count = bench.count_answers(sent, answers)
    assert count.answers == {1: 1, 2: 2, 3: 2, 4: 0}
    assert count.answered == 3
    assert count.unanswered == [4] and count.repeated == [2, 3] and count.unexpected == [99]
    assert count.outcomes == {("in_place", 0, "accepted"): 1, ("nan_position", 2, "non_finite"): 1,
                              ("forward_back", 1, "superseded"): 1}


def test_rss_growth_compares_the_last_minute_with_the_first_minute_after_warm_up():
    # warm-up samples (huge) are ignored; baseline [60, 120) median 100, last minute median 112
    samples = [(t, 500.0) for t in range(0, 60, 10)] + [(t, 100.0) for t in range(60, 120, 10)]
    samples += [(t, 105.0) for t in range(120, 240, 10)] + [(t, 112.0) for t in range(240, 310, 10)]
    assert bench.rss_growth(samples) == pytest.approx(0.12)
    flat = [(t, 200.0) for t in range(0, 130, 10)]
    assert bench.rss_growth(flat) == pytest.approx(0.0)
    # two minutes: the windows coincide; shorter: no verdict
    two = [(t, 100.0 + t) for t in range(0, 121, 10)]
    assert bench.rss_growth(two) == pytest.approx(0.0, abs=0.1)
    assert bench.rss_growth([(t, 100.0) for t in range(0, 100, 10)]) is None
    assert bench.rss_growth([]) is None


def test_tick_stats_rate_from_stamps_and_solve_percentiles():
    stamps = [100.0 + 0.05 * k for k in range(201)]  # 20 Hz for 10 s, out of order
    stats = bench.tick_stats(reversed(stamps), [0.01] * 198 + [0.5, 0.5, 0.5])
    assert stats["tick_hz"] == pytest.approx(20.0)
    assert stats["solve_p50_s"] == pytest.approx(0.01)
    assert stats["solve_p99_s"] == pytest.approx(0.5)
    assert bench.tick_stats([1.0], []) == {"tick_hz": None, "solve_p50_s": None, "solve_p99_s": None}


def test_failures_name_every_broken_criterion():
    good = bench.count_answers({1: "in_place"}, [(1, 0, "accepted")])
    assert bench.failures(good, 0, 0.05, 3.0, True) == []
    assert bench.failures(good, 0, None, 3.0, True) == []  # too short to tell is not a failure
    bad = bench.count_answers({1: "in_place", 2: "upside_down"}, [(1, 0, "accepted"), (1, 0, "accepted")])
    why = bench.failures(bad, 2, 0.11, None, False)
    assert len(why) == 6
    assert bench.failures(good, 0, 0.05, 15.5, True) == ["serve did not exit within 15 s of SIGINT"]


def test_help_and_serve_arguments_after_double_dash():
    args, serve_args = bench.parse_args(["--minutes", "2", "--domain-id", "76", "--", "--single-process"])
    assert (args.minutes, args.period, args.domain_id) == (2.0, 4.0, 76) and serve_args == ["--single-process"]
    with pytest.raises(SystemExit) as exit_:
        bench.parse_args(["--help"])
    assert exit_.value.code == 0


def test_meta_has_the_date_command_cores_and_load():
    meta = bench.machine_meta(["--minutes", "2"])
    assert meta["command"] == "python tests/benchmarks/bench_serve.py --minutes 2"
    assert meta["date_utc"].endswith("Z") and meta["cpu_count"] >= 1 and len(meta["load_average_before"]) == 3


def test_rss_of_this_process_and_its_children():
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        deadline = time.monotonic() + 10
        while child.pid not in bench.children(os.getpid()) and time.monotonic() < deadline:
            time.sleep(0.05)
        sample = bench.sample_rss(os.getpid())
    finally:
        child.kill()
        child.wait()
    assert any(name.startswith("serve[") for name in sample)  # the root is labelled serve
    assert any(name.endswith(f"[{child.pid}]") for name in sample) and all(v > 0 for v in sample.values())
    assert bench.rss_kib(child.pid) is None  # gone


def test_the_bench_plans_are_answered_as_intended(ros):
    """Valid plans admitted one after the other from the same stance, every
    bad kind refused, by the real contact_sequence node (in-process)."""
    from pipeline_fixtures import lpg_msgs as msgs

    from centroidal_lpg.nodes.contact_sequence_node import ContactSequenceNode

    node = ros.add(ContactSequenceNode(context=ros.context))
    plan_id, durations = 1, []
    for kind in bench.VALID_KINDS * 2:
        sequence = node.submit(bench.valid_plan(msgs, plan_id, kind))
        assert sequence is not None, (kind, node.rejected[-1:])
        durations.append(sequence.duration)
        plan_id += 1
    reasons = {}
    for kind in bench.BAD_KINDS:
        assert node.submit(bench.bad_plan(msgs, plan_id, kind)) is None, kind
        reasons[kind] = node.rejected[-1].reason
        plan_id += 1
    # the last valid plan still admits after the refusals
    assert node.submit(bench.valid_plan(msgs, plan_id, "in_place")) is not None
    assert reasons == {"nan_position": "non_finite", "negative_duration": "bad_duration",
                       "unknown_effector": "unknown_effector", "upside_down": "bad_normal"}
    assert durations == pytest.approx([1.9] * len(durations))  # what --period's help promises
