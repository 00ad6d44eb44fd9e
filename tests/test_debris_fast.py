"""Table II's fast path: the fallback solve on the same OCP, the feet-only OCPs."""

from __future__ import annotations

import dataclasses

import pytest

from centroidal_lpg.experiments.debris import DebrisTiming
from centroidal_lpg.experiments.debris_run import (DEBRIS_EFFECTORS, DebrisConfig, DebrisWorker, fast_config,
                                                   intervals_for)
from centroidal_lpg.ocp import CentroidalOcp

# interpreted: the compiled functions of new sizes take minutes to build
SHORT = dataclasses.replace(fast_config(DebrisConfig(stones=2, intervals_per_second=5.0, with_ik=False,
                                                     timing=DebrisTiming(0.8, 0.4, 0.4, 0.6))), compiled=False)


@pytest.fixture(scope="module")
def worker() -> DebrisWorker:
    return DebrisWorker(SHORT)


def test_fast_config_solves_the_wrench_formulations_at_its_barrier(worker):
    sequence = worker.sequence("simple", 0)
    ocp = worker.ocp("CWC", intervals_for(sequence.duration, len(sequence.phases), SHORT.intervals_per_second))
    assert ocp.settings.solver == "fatrop" and ocp.settings.barrier_init == 1e-2
    assert ocp.slot_names == DEBRIS_EFFECTORS
    assert worker.config.ocp_settings("FWC").solver == "ipopt" == worker.config.ocp_settings("LWC").solver
    solution, fields = worker.solve("CWC", sequence)
    assert fields["ocp_success"] and "fallback" not in fields
    assert fields["solve_s"] == solution.solve_time_s


def test_a_failed_fatrop_solve_is_solved_again_by_ipopt_on_the_same_ocp(worker):
    sequence = worker.sequence("difficult", 1)
    intervals = intervals_for(sequence.duration, len(sequence.phases), SHORT.intervals_per_second)
    # 3 iterations: fatrop stops unconverged, and so does the fallback (the same settings)
    capped = dataclasses.replace(SHORT.ocp_settings("CWC"), max_iterations=3)
    worker._ocps[("CWC", intervals)] = CentroidalOcp(worker.robot, capped, intervals, DEBRIS_EFFECTORS)
    solution, fields = worker.solve("CWC", sequence)
    assert fields["fallback"] and fields["first_iterations"] == 4 and fields["iterations"] == 3
    assert fields["status"] == "Maximum_Iterations_Exceeded" and fields["reason"] == "ocp_Maximum_Iterations_Exceeded"
    assert fields["first_status"] != fields["status"]  # fatrop's own status
    assert fields["solve_s"] == pytest.approx(fields["first_s"] + solution.solve_time_s)
    assert not fields["ocp_success"]
