"""Experiment scenarios and the debris generator (fast: no OCP)."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from centroidal_lpg.experiments.debris import FOOT_Y, RANGES, STONE_COUNT, debris_dict, debris_scenario, sample_offsets
from centroidal_lpg.experiments.debris_run import (FORMULATIONS, DebrisConfig, compare_ik, ik_failure_kinds, matching,
                                                   summarize, work_items)
from centroidal_lpg.exceptions import PlanError
from centroidal_lpg.experiments.scenarios import BUILDERS
from centroidal_lpg.scenario import load_scenario, scenario_from_dict, scenario_path

SCENARIOS = ["flat_walk", *BUILDERS]


def _placements(sequence, effector):
    """Distinct placements of an effector, in order."""
    seen = []
    for phase in sequence.phases:
        patch = phase.contact(effector)
        if patch is not None and (not seen or not np.allclose(seen[-1].position_world, patch.position_world)):
            seen.append(patch)
    return seen


@pytest.mark.parametrize("name", SCENARIOS)
def test_scenario_loads_and_validates(name):
    scenario = load_scenario(name)
    assert scenario.sequence.duration > 0
    assert all(phase.contacts for phase in scenario.sequence.phases)
    assert scenario.terrain, "every experiment shows its terrain"


@pytest.mark.parametrize("name", list(BUILDERS))
def test_yaml_matches_builder(name):
    """The committed YAML is what the builder writes (regenerate with `... experiments scenarios`)."""
    assert yaml.safe_load(scenario_path(name).read_text()) == yaml.safe_load(yaml.safe_dump(BUILDERS[name]()))


def test_exp1_long_steps_strides_and_duration():
    sequence = load_scenario("exp1_long_steps").sequence
    assert sequence.duration == pytest.approx(8.0)
    strides = [np.linalg.norm(b.position_world - a.position_world)
               for eff in ("left_sole", "right_sole") for a, b in zip(_placements(sequence, eff), _placements(sequence, eff)[1:])]
    assert max(strides) == pytest.approx(0.9)
    first, last = sequence.phases[0], sequence.phases[-1]
    assert len(first.contacts) == len(last.contacts) == 2  # rest to rest on both feet


def test_exp2_stairs_geometry_and_timing():
    sequence = load_scenario("exp2_stairs").sequence
    heights = [p.position_world[2] for p in _placements(sequence, "right_sole")]
    assert np.allclose(np.diff(heights), 0.10) and len(heights) == 7
    inner = sequence.phases[1:-1]
    assert {round(p.duration, 6) for p in inner if len(p.contacts) == 1} == {1.4}
    assert {round(p.duration, 6) for p in inner if len(p.contacts) == 2} == {0.2}
    assert sequence.duration == pytest.approx(24.0)


def test_exp3_handrail_supports_and_reach():
    sequence = load_scenario("exp3_handrail").sequence
    inner = sequence.phases[1:-1]
    assert {round(p.duration, 6) for p in inner if len(p.contacts) == 2} == {1.8}
    assert {round(p.duration, 6) for p in inner if len(p.contacts) == 3} == {0.4}
    assert any(set(p.effectors) == {"left_sole", "right_gripper"} for p in inner)
    for phase in sequence.phases:
        grip = phase.contact("right_gripper")
        if grip is None:
            continue
        feet = [c.position_world for c in phase.contacts if c.effector != "right_gripper"]
        centre = np.mean(feet, axis=0)
        assert abs(grip.position_world[1] - centre[1]) < 0.6
        assert 0.6 < grip.position_world[2] - min(f[2] for f in feet) < 1.1
        assert grip.normal_world[2] > 0.9 and grip.normal_world[1] > 0.0  # up-ish, inward (rail on the right)
    heights = [p.position_world[2] for p in _placements(sequence, "left_sole")]
    assert np.allclose(np.diff(heights), 0.15) and len(heights) == 5


def test_quadruped_walk_is_solo12_on_uneven_ground():
    sequence = load_scenario("quadruped_walk").sequence
    assert sequence.robot == "solo12"
    heights = {round(float(c.position_world[2]), 6) for p in sequence.phases for c in p.contacts}
    assert len(heights) > 2


@pytest.mark.parametrize("set_name", list(RANGES))
def test_debris_offsets_respect_ranges(set_name):
    low, high = RANGES[set_name]
    offsets = sample_offsets(np.random.default_rng(0), set_name, 2000)
    assert np.all(offsets >= low) and np.all(offsets <= high)
    span = high - low
    assert np.all(offsets.min(axis=0) < low + 0.02 * span) and np.all(offsets.max(axis=0) > high - 0.02 * span)


@pytest.mark.parametrize("set_name", list(RANGES))
def test_debris_placements_follow_offsets(set_name):
    low, high = RANGES[set_name]
    for seed in range(20):
        sequence = debris_scenario(set_name, seed).sequence
        right, left = _placements(sequence, "right_sole"), _placements(sequence, "left_sole")
        stones = [p for pair in zip(right[1:], left[1:]) for p in pair]  # alternating, right first
        assert len(stones) == STONE_COUNT
        previous = [left[0], *stones[:-1]]
        for index, (stone, before) in enumerate(zip(stones, previous)):
            delta = stone.position_world - before.position_world
            side = -1.0 if index % 2 == 0 else 1.0
            assert low[1] - 1e-9 <= delta[1] - side * 2 * FOOT_Y <= high[1] + 1e-9
            assert low[2] - 1e-9 <= delta[2] <= high[2] + 1e-9
            roll = np.arctan2(stone.rotation_world[2, 1], stone.rotation_world[2, 2])
            pitch = -np.arcsin(stone.rotation_world[2, 0])
            assert low[3] - 1e-9 <= roll <= high[3] + 1e-9 and low[4] - 1e-9 <= pitch <= high[4] + 1e-9
        # every foot's stride (x) lies in the set's range, but the right foot's first half stride
        strides = np.concatenate([np.diff([p.position_world[0] for p in right])[1:],
                                  np.diff([p.position_world[0] for p in left])])
        assert np.all(strides >= low[0] - 1e-9) and np.all(strides <= high[0] + 1e-9)
        assert right[1].position_world[0] <= high[0] / 2 + 1e-9


def test_debris_is_seeded_and_reproducible():
    a, b = debris_scenario("simple", 7).sequence, debris_scenario("simple", 7).sequence
    c = debris_scenario("simple", 8).sequence
    d = debris_scenario("difficult", 7).sequence
    positions = lambda s: np.array([c.position_world for p in s.phases for c in p.contacts])  # noqa: E731
    assert np.array_equal(positions(a), positions(b))
    assert not np.allclose(positions(a)[-1], positions(c)[-1])
    assert not np.allclose(positions(a)[-1], positions(d)[-1])
    assert np.allclose(positions(debris_scenario("simple", 7, stones=3).sequence)[:5], positions(a)[:5])


def test_a_debris_crossing_loads_by_name_with_the_benchmark_settings():
    config = DebrisConfig()
    by_name = load_scenario("debris_difficult_31", plan_id=4)
    benchmark = debris_scenario("difficult", 31, config.timing, config.friction, config.stones)
    assert by_name.name == "debris_difficult_31" and by_name.sequence.plan_id == 4
    assert len(by_name.terrain) == len(benchmark.terrain) == STONE_COUNT + 1
    stones = by_name.sequence.phases[-1].contacts  # the stones' friction is the benchmark's
    assert all(contact.friction_coefficient == config.friction for contact in stones)
    for mine, theirs in zip(by_name.sequence.phases, benchmark.sequence.phases, strict=True):
        assert mine.duration == theirs.duration
        for a, b in zip(mine.contacts, theirs.contacts, strict=True):
            assert a.effector == b.effector and a.friction_coefficient == b.friction_coefficient
            assert np.array_equal(a.position_world, b.position_world)
    for bad in ("debris_medium_3", "debris_simple_", "debris_simple_3x"):
        with pytest.raises(PlanError, match="debris_<simple|difficult>_<seed>"):
            load_scenario(bad)


def test_debris_dict_round_trips_through_yaml():
    offsets = sample_offsets(np.random.default_rng(3), "difficult")
    data = debris_dict(offsets)
    again = scenario_from_dict(yaml.safe_load(yaml.safe_dump(data)))
    assert len(again.terrain) == STONE_COUNT + 1
    top_faces = [box.center_world + box.rotation_world @ np.array([0, 0, box.size[2] / 2]) for box in again.terrain[:-1]]
    soles = [s["xyz"] for s in data["steps"]]
    assert np.allclose(top_faces, soles, atol=1e-5)  # each sole sits on its stone's top face


def test_work_items_interleave_sets():
    items = work_items(3)
    assert items[:2] == [("simple", 0), ("difficult", 0)] and len(items) == 6


def test_summarize_schema_and_counts():
    records = [
        {"set": "simple", "seed": 0, "results": {
            "FWC": {"ocp_success": True, "ik_success": True, "solve_s": 1.0, "iterations": 10},
            "CWC": {"ocp_success": True, "ik_success": False, "ik_reasons": ["ik_torque"], "solve_s": 2.0,
                    "iterations": 12, "ik_s": 1.0},
            "LWC": {"ocp_success": False, "ik_success": False, "reason": "lwc_too_large"}}},
        {"set": "simple", "seed": 1, "results": {
            "FWC": {"ocp_success": False, "ik_success": False, "reason": "ocp_1", "solve_s": 3.0, "iterations": 200},
            "CWC": {"ocp_success": True, "ik_success": True, "solve_s": 4.0, "iterations": 14, "ik_s": 2.0},
            "LWC": {"ocp_success": True, "ik_success": True, "solve_s": 5.0, "iterations": 20}}}]
    summary = summarize(records, requested=2)
    for set_name in ("simple", "difficult"):
        for formulation in FORMULATIONS:
            entry = summary[set_name][formulation]
            assert {"n", "ocp_success", "ik_success", "failures", "solve_s"} <= set(entry)
            assert set(entry["solve_s"]) == {"median", "p90"}
    assert summary["difficult"]["CWC"]["n"] == 0
    cwc = summary["simple"]["CWC"]
    assert cwc["n"] == 2 and cwc["ocp_success"] == 1.0 and cwc["ik_success"] == 0.5
    assert cwc["failures"] == {"ik_torque": 1} and cwc["solve_s"]["median"] == pytest.approx(3.0)
    assert cwc["ik_s_median"] == pytest.approx(1.5) and summary["simple"]["LWC"]["ik_s_median"] is None
    assert summary["simple"]["LWC"]["failures"] == {"lwc_too_large": 1}
    assert summary["simple"]["FWC"]["failures"] == {"ocp_1": 1}


def test_records_of_another_config_are_not_resumed():
    ours, theirs = DebrisConfig(), DebrisConfig(solver="fatrop", tolerance=1e-3)
    assert ours.key != theirs.key and ours.key["solver"] == "ipopt"
    records = [{"set": "simple", "seed": 0, "config": theirs.key, "results": {}},
               {"set": "simple", "seed": 0, "results": {}},  # written before records carried their config
               {"set": "simple", "seed": 1, "config": ours.key, "results": {}}]
    assert [r["seed"] for r in matching(records, ours)] == [1]
    assert [r["seed"] for r in matching(records, theirs)] == [0]


def test_ik_failure_kinds_from_messages():
    assert ik_failure_kinds("3 QP steps failed; torque 1.20 x the effort limit of j at t = 1 s") == \
        ["ik_qp_failed", "ik_torque"]
    assert ik_failure_kinds("2 position and 0 velocity limit violations") == ["ik_joint_limits"]
    assert ik_failure_kinds("something new") == ["ik_other"]


def test_summary_of_records_of_another_config_names_what_differs(tmp_path):
    """The summary refuses records of another debris config, keeps the old debris.json, and says which
    fields differ (here the OCP weights, with the same IK)."""
    import argparse
    import dataclasses

    from centroidal_lpg.experiments.__main__ import write_summary

    older = dataclasses.replace(DebrisConfig(), weight_proxy=1.0, weight_angular_momentum=0.0)
    records = [{"set": "simple", "seed": 0, "config": older.key, "results": {}}]
    (tmp_path / "debris.json").write_text("{}")
    args = argparse.Namespace(no_ik=False, quick=False, n=None, workers=2, fast=False)
    with pytest.raises(SystemExit, match="differ in weight_angular_momentum, weight_proxy"):
        write_summary(args, tmp_path, 1000, records)
    assert (tmp_path / "debris.json").read_text() == "{}"


def test_ik_comparison_counts_only_plans_every_ik_tracked_and_lists_the_ones_that_differ():
    import dataclasses

    config = DebrisConfig()
    other_ik, other_ocp = (dataclasses.replace(config, ik="r0-test"), dataclasses.replace(config, weight_proxy=1.0))

    def record(made_with, seed, **results):
        return {"set": "simple", "seed": seed, "config": made_with.key,
                "results": {f: {"ocp_success": True, "ik_success": ok, "ik_com_rms_m": rms}
                            for f, (ok, rms) in results.items()}}

    records = [record(config, 0, FWC=(True, 0.001), CWC=(True, 0.004)),
               record(other_ik, 0, FWC=(True, 0.002), CWC=(False, 0.012)),
               record(config, 1, LWC=(True, 0.003)),  # the other IK never tracked it
               record(other_ocp, 0, FWC=(False, 0.02), CWC=(False, 0.02))]  # other OCPs: not comparable
    comparison = compare_ik(records, config)
    assert comparison["plans"] == 2
    assert comparison["by_ik"][config.ik] == {"tracked": 2, "com_rms_median_m": 0.0025, "com_rms_max_m": 0.004}
    assert comparison["by_ik"]["r0-test"]["tracked"] == 1
    assert comparison["differ"] == [("simple", 0, "CWC", {config.ik: (True, 0.004), "r0-test": (False, 0.012)})]
    alone = compare_ik(records, config, iks=[config.ik[:3]])  # one IK: every plan it tracked
    assert alone["plans"] == 3 and list(alone["by_ik"]) == [config.ik] and alone["differ"] == []


def test_status_and_ik_comparison_commands_print_from_the_records_and_write_nothing(tmp_path, capsys):
    import dataclasses
    import json

    from centroidal_lpg.experiments.__main__ import main

    config = DebrisConfig()
    results = {f: {"ocp_success": True, "ik_success": True, "ik_com_rms_m": 0.001, "solve_s": 1.0} for f in FORMULATIONS}
    failed = {**results, "CWC": {**results["CWC"], "ik_success": False, "ik_com_rms_m": 0.012}}
    lines = [{"set": "simple", "seed": 0, "config": config.key, "results": results},
             {"set": "simple", "seed": 0, "config": dataclasses.replace(config, ik="r0-test").key, "results": failed}]
    (tmp_path / "debris_records.jsonl").write_text("".join(json.dumps(line) + "\n" for line in lines))
    assert main(["status", "--out", str(tmp_path)]) == 0
    assert "1 crossings of 2000" in capsys.readouterr().out
    assert main(["compare-ik", "--out", str(tmp_path)]) == 0
    printed = capsys.readouterr().out
    assert "3 OCP successes tracked by every IK" in printed
    assert f"differs: simple 0 CWC: r0-test failed (12.00 mm), {config.ik} tracked (1.00 mm)" in printed
    assert sorted(path.name for path in tmp_path.iterdir()) == ["debris_records.jsonl"]


def test_summarize_command_writes_the_summary_and_the_distributions_figure_the_readme_shows(tmp_path):
    import json

    from centroidal_lpg.experiments.__main__ import main
    from centroidal_lpg.experiments.report import write_readme

    config = DebrisConfig()
    results = {f: {"ocp_success": True, "ik_success": True, "ik_com_rms_m": 0.001 * (i + 1), "solve_s": 1.0 + i}
               for i, f in enumerate(FORMULATIONS)}
    lines = [{"set": s, "seed": seed, "config": config.key, "results": results}
             for s in ("simple", "difficult") for seed in range(3)]
    (tmp_path / "debris_records.jsonl").write_text("".join(json.dumps(line) + "\n" for line in lines))
    assert main(["summarize", "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "debris.json").read_text())
    assert summary["_meta"]["n_per_set"] == {"simple": 3, "difficult": 3}
    figure = tmp_path / "table2_distributions.png"
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    readme = write_readme(tmp_path, None, summary, []).read_text()
    assert "![Table II: solve times and IK CoM errors of the OCP successes](table2_distributions.png)" in readme
