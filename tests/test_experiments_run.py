"""The debris benchmark end to end on short crossings (slow: builds OCPs)."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from centroidal_lpg.cwc import ExactCwc
from centroidal_lpg.experiments.consistency import check_consistency
from centroidal_lpg.experiments.debris import DebrisTiming, debris_scenario
from centroidal_lpg.experiments.debris_run import (FORMULATIONS, DebrisConfig, formulation_settings, intervals_for,
                                                   table2_ik_settings,
                                                   load_trajectory, matching, read_records, run_debris, solution_name,
                                                   summarize)
from wb_ik.settings import TaskGains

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
    # Records of another IK are tracked again from the stored solutions, not solved again.
    solutions = tmp_path / "debris_solutions" / SHORT.solver_digest
    stored = sorted(solutions.glob("*.npz"))
    successes = [(r, f) for r in records for f, result in r["results"].items() if result["ocp_success"]]
    assert successes and len(stored) == len(successes)
    older = [{**r, "config": {**r["config"], "ik": "r0-000000000000"}} for r in records]
    records_path.write_text("".join(json.dumps(r) + "\n" for r in older))
    retracked = {(r["set"], r["seed"]): r for r in run_debris(1, records_path, SHORT, workers=1, progress=False)}
    assert len(records_path.read_text().splitlines()) == 4
    for record in records:
        for formulation, result in record["results"].items():
            new = retracked[(record["set"], record["seed"])]["results"][formulation]
            assert new["solve_s"] == result["solve_s"]  # the OCP part is the record's, not a new solve
            assert new["ik_success"] == result["ik_success"]
            if result["ocp_success"]:  # the same IK on the same plan: the same motion
                assert new["ik_com_rms_m"] == pytest.approx(result["ik_com_rms_m"], rel=1e-9, abs=1e-12)
    # Another OCP config has its own solutions folder: its records are never tracked from these.
    assert dataclasses.replace(SHORT, weight_proxy=2.0).solver_digest != SHORT.solver_digest
    assert dataclasses.replace(SHORT, ik="r0-000000000000").solver_digest == SHORT.solver_digest
    record, formulation = successes[0]
    trajectory = load_trajectory(solutions / solution_name(record["set"], record["seed"], formulation))
    assert trajectory.com.shape[1] == 3 and np.isfinite(trajectory.com).all() and trajectory.contact_forces


@pytest.mark.slow
def test_records_of_another_ik_are_neither_resumed_nor_run(tmp_path):
    settings = table2_ik_settings()
    assert SHORT.ik == settings.fingerprint
    stiffer = dataclasses.replace(settings, com=TaskGains(2 * settings.com.weight, settings.com.kp, settings.com.kd))
    assert stiffer.fingerprint != settings.fingerprint
    record = {"set": "simple", "seed": 0, "config": SHORT.key}
    other = {**record, "config": {**SHORT.key, "ik": stiffer.fingerprint}}
    assert matching([record, other], SHORT) == [record]
    with pytest.raises(ValueError, match="config/ik.yaml"):
        run_debris(1, tmp_path / "records.jsonl", dataclasses.replace(SHORT, ik=stiffer.fingerprint), progress=False)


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
    ocp = CentroidalOcp(load_robot("talos"), config.ocp_settings("CWC"), intervals)
    solution = ocp.solve(sequence)
    assert solution.converged and solution.iterations < 60
    check = check_consistency(ocp, sequence, solution.grid, solution.trajectory)
    assert check.consistent and check.missing_nodes == 0


@pytest.mark.slow
def test_tuned_alpha_gives_a_difficult_crossing_the_ik_can_track():
    """Difficult seed 2: at the paper's fixed alpha = 0.3 the IK's CoM RMS was 15.5 mm (limit 10 mm), the
    motion pushed around by cones that left no standing wrench on tilted single supports. Tuned per phase,
    every alpha is between the certified one and 1/sqrt(5), its sampled boundary is in the exact CWC, the
    solution is dynamically consistent and the IK tracks it."""
    from wb_ik import WholeBodyIk

    from centroidal_lpg.cwc import sphere_directions
    from centroidal_lpg.ocp import CentroidalOcp
    from centroidal_lpg.robot import load_robot

    config = DebrisConfig()
    assert config.cwc_alpha == "tuned"
    robot = load_robot("talos")
    sequence = debris_scenario("difficult", 2, config.timing, config.friction, config.stones).sequence
    intervals = intervals_for(sequence.duration, len(sequence.phases), config.intervals_per_second)
    ocp = CentroidalOcp(robot, config.ocp_settings("CWC"), intervals)
    solution = ocp.solve(sequence)
    assert solution.converged
    alphas = []
    for phase in sequence.phases:
        cone = ocp._phase_cone(phase)
        alphas.append(cone.alpha)
        assert cone.guaranteed_alpha - 1e-12 <= cone.alpha <= cone.symmetric_alpha + 1e-12
        points, normals, mus = ocp._phase_points(phase)
        exact = ExactCwc.from_arrays(points, normals, mus, reference_point=ocp.reference_point(phase))
        if cone.alpha > cone.guaranteed_alpha:
            # a sample set the dichotomy did not see (seed 7)
            assert np.mean([exact.contains(w) for w in cone.boundary(sphere_directions(16, cone.rank - 1, 7),
                                                                          cone.alpha)]) >= 0.9
    print(f"tuned alphas: {np.round(alphas, 3).tolist()}")
    assert np.mean(np.array(alphas) > 0.3) > 0.5  # most phases allow more than the paper's 0.3
    check = check_consistency(ocp, sequence, solution.grid, solution.trajectory)
    assert check.consistent
    forces = {name: np.nan_to_num(f, nan=0.0) for name, f in solution.trajectory.contact_forces.items()}
    report = WholeBodyIk(robot, table2_ik_settings()).track(
        sequence, dataclasses.replace(solution.trajectory, contact_forces=forces), dt=config.ik_dt).report
    assert report.com_rms_m < 0.01 and report.limit_violations == 0, report.message


@pytest.mark.slow
def test_lwc_solution_is_consistent_with_one_facet_slot_inside_phases():
    """LWC on a two-stone crossing: a node inside a phase carries its facets once (its second slot free), a
    node on a switch the facets of both phases; the solution's wrenches have exact force distributions."""
    from centroidal_lpg.ocp import CentroidalOcp, initial_state
    from centroidal_lpg.robot import load_robot

    sequence = debris_scenario("simple", 0, SHORT.timing, SHORT.friction, SHORT.stones).sequence
    intervals = intervals_for(sequence.duration, len(sequence.phases), SHORT.intervals_per_second)
    ocp = CentroidalOcp(load_robot("talos"), formulation_settings("LWC", SHORT.tolerance, SHORT.solver), intervals)
    solution = ocp.solve(sequence)
    assert solution.converged
    check = check_consistency(ocp, sequence, solution.grid, solution.trajectory)
    assert check.consistent and check.missing_nodes == 0
    _, _, _, _, ubg = ocp.parameters(sequence, solution.grid, initial_state(sequence, ocp.robot))
    rows = ocp.settings.linear_cone_rows
    phases = [sequence.phases[i] for i in solution.grid.phase_of_interval]
    for k in range(1, ocp.intervals):
        second_slot = ocp.path_rows[k][rows:2 * rows]
        assert np.isinf(ubg[second_slot]).all() == (phases[k - 1] is phases[k]), k
