"""The debris benchmark end to end on short crossings (slow: builds OCPs)."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from centroidal_lpg.experiments.consistency import check_consistency
from centroidal_lpg.experiments.debris import DebrisTiming, debris_scenario
from centroidal_lpg.experiments.debris_run import (FORMULATIONS, DebrisConfig, formulation_settings, intervals_for,
                                                   read_records, run_debris, summarize)

SHORT = DebrisConfig(stones=2, intervals_per_second=5.0, ik_dt=0.01, timing=DebrisTiming(swing=0.8, support=0.4, initial=0.4,
                                                                            final=0.6))


@pytest.mark.slow
def test_two_scenario_debris_run_produces_the_schema(tmp_path):
    records_path = tmp_path / "records.jsonl"
    records = run_debris(1, records_path, SHORT, workers=2, progress=False)
    assert sorted((r["set"], r["seed"]) for r in records) == [("difficult", 0), ("simple", 0)]
    assert read_records(records_path) and len(records_path.read_text().splitlines()) == 2
    for record in records:
        assert set(record["results"]) == set(FORMULATIONS)
        for result in record["results"].values():
            assert result["ocp_success"] or "reason" in result  # every failure names its kind
            if result["ocp_success"]:
                assert result["missing_nodes"] == 0 and result["force_residual"] < 1e-3
                assert isinstance(result["ik_success"], bool) and "ik_message" in result
    summary = json.loads(json.dumps(summarize(records, requested=1)))
    for set_name in ("simple", "difficult"):
        for formulation in FORMULATIONS:
            entry = summary[set_name][formulation]
            assert entry["n"] == 1
            assert 0.0 <= entry["ocp_success"] <= 1.0 and 0.0 <= entry["ik_success"] <= entry["ocp_success"]
            assert set(entry["solve_s"]) == {"median", "p90"}
    # A second call resumes: nothing left to do, same records.
    again = run_debris(1, records_path, SHORT, workers=1, progress=False)
    assert len(records_path.read_text().splitlines()) == 2 and len(again) == 2


@pytest.mark.slow
def test_consistency_check_accepts_fwc_and_flags_corrupted_forces():
    from centroidal_lpg.ocp import CentroidalOcp
    from centroidal_lpg.robot import load_robot

    sequence = debris_scenario("simple", 1, SHORT.timing, SHORT.friction, SHORT.stones).sequence
    intervals = intervals_for(sequence.duration, len(sequence.phases), SHORT.intervals_per_second)
    ocp = CentroidalOcp(load_robot("talos"), formulation_settings("FWC", SHORT.tolerance), intervals)
    solution = ocp.solve(sequence)
    assert solution.converged
    check = check_consistency(ocp, sequence, solution.grid, solution.trajectory)
    assert check.consistent and check.cone_violation <= 1e-5 and check.force_residual < 1e-6

    scaled = {k: 1.05 * v for k, v in solution.trajectory.contact_forces.items()}
    worse = check_consistency(ocp, sequence, solution.grid, dataclasses.replace(solution.trajectory, contact_forces=scaled))
    assert not worse.consistent and worse.force_residual == pytest.approx(0.05, rel=0.2)

    missing = {k: v.copy() for k, v in solution.trajectory.contact_forces.items()}
    missing["left_sole"][0] = np.nan
    gone = check_consistency(ocp, sequence, solution.grid, dataclasses.replace(solution.trajectory, contact_forces=missing))
    assert not gone.consistent and gone.missing_nodes == 1

    # No distribution at a ballistic node (the planned wrench is zero): zero forces reproduce it.
    ballistic = dataclasses.replace(solution.trajectory, contact_forces=missing,
                                    com_acceleration=solution.trajectory.com_acceleration.copy(),
                                    angular_momentum_rate=solution.trajectory.angular_momentum_rate.copy())
    for name in ballistic.contact_forces:
        ballistic.contact_forces[name][0] = np.nan
    ballistic.com_acceleration[0] = [0.0, 0.0, -9.81]
    ballistic.angular_momentum_rate[0] = 0.0
    flight = check_consistency(ocp, sequence, solution.grid, ballistic)
    assert flight.missing_nodes == 0 and flight.force_residual < 1e-3
    ballistic.com_acceleration[0] = [0.0, 0.0, -9.0]  # 0.08 mg that no force explains
    assert check_consistency(ocp, sequence, solution.grid, ballistic).missing_nodes == 1

    # Tangential forces beyond mu f_n on one support point: out of the cone.
    sliding = {k: v.copy() for k, v in solution.trajectory.contact_forces.items()}
    patch = sequence.phases[0].contact("right_sole")
    tangent = np.cross(patch.normal_world, [0.0, 1.0, 0.0])
    sliding["right_sole"][0, 0] += 2.0 * patch.friction_coefficient * np.linalg.norm(sliding["right_sole"][0, 0]) * tangent
    off = check_consistency(ocp, sequence, solution.grid, dataclasses.replace(solution.trajectory, contact_forces=sliding))
    assert not off.consistent and off.cone_violation > 1e-3


@pytest.mark.slow
def test_full_debris_cwc_converges_at_the_default_tolerance():
    """Simple seed 1, 12 stones: fatrop stalled at its iteration cap on this CWC (dual residual 8e-3 under a
    ~1e3 inertia regularisation); the runner's ipopt converges in tens of iterations at tolerance 1e-4."""
    from centroidal_lpg.ocp import CentroidalOcp
    from centroidal_lpg.robot import load_robot

    config = DebrisConfig()
    sequence = debris_scenario("simple", 1, config.timing, config.friction, config.stones).sequence
    intervals = intervals_for(sequence.duration, len(sequence.phases), config.intervals_per_second)
    ocp = CentroidalOcp(load_robot("talos"), formulation_settings("CWC", config.tolerance, config.solver), intervals)
    solution = ocp.solve(sequence)
    assert solution.converged and solution.iterations < 60
    check = check_consistency(ocp, sequence, solution.grid, solution.trajectory)
    assert check.consistent and check.missing_nodes == 0
