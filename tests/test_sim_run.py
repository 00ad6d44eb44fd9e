"""``python -m centroidal_lpg.run --sim``: the whole stepped pipeline with the
robot in MuJoCo, closed loop, recorded. Two steps of flat_walk at its own
timing complete with the CoM within 5 cm of the lpg's reference and no foot
slipping 2 cm; the same walk survives the lpg node being killed in single
support and restarted 0.5 s later (it re-plans from the measured state)."""

from __future__ import annotations

import time

import numpy as np
import pytest

from pipeline_fixtures import domain_id_for, lpg_msgs  # noqa: F401

pytest.importorskip("mujoco")
pytest.importorskip("centroidal_lpg.mpc", reason="the receding-horizon module has not landed")

from centroidal_lpg.bag.reader import read_messages, topics  # noqa: E402
from centroidal_lpg.nodes.conversions import time_from_msg, xyz_of  # noqa: E402
from centroidal_lpg.run import SIM_JOINT_STATES, RunOptions, SteppedPipeline, run_sim, sim_result  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.slow]
RATE = 10.0
TWO_STEPS = """
name: flat_walk_two_steps
description: the first two steps of flat_walk, at its timing.
robot: talos
initial_duration: 0.6
final_duration: 0.8
swing_duration: 0.8
support_duration: 0.25
start:
  left_sole: {xyz: [0.0, 0.085, 0.0]}
  right_sole: {xyz: [0.0, -0.085, 0.0]}
steps:
  - {effector: right_sole, xyz: [0.15, -0.085, 0.0]}
  - {effector: left_sole, xyz: [0.30, 0.085, 0.0]}
"""


def _plan(tmp_path):
    path = tmp_path / "two_steps.yaml"
    path.write_text(TWO_STEPS)
    return str(path)


def test_sim_run_walks_closed_loop_and_records_the_robot(tmp_path):
    options = RunOptions(scenario=_plan(tmp_path), rate=RATE, horizon=1.5, bag=str(tmp_path / "bag"),
                         closed_loop=True, sim=True, domain_id=domain_id_for(64))
    bag, result = run_sim(options)
    print(result.format())
    assert result.survived and not result.fell
    assert result.metrics.max_com_error < 0.05
    assert result.metrics.max_foot_slip < 0.02
    counts = {t.topic: t.count for t in topics(bag)}
    # physics at 500 Hz, published at 100 Hz over the plan and the settling time
    assert counts["/" + SIM_JOINT_STATES] >= 100 * result.sim_time_s - 2
    for topic in ("/centroidal_state_measured", "/base_pose", "/clock", "/joint_states", "/centroidal_reference"):
        assert counts.get(topic, 0) > 0, topic
    data = read_messages(bag, ["/centroidal_state_measured", "/centroidal_reference"])
    measured = {time_from_msg(m.header.stamp): m for _, m in data["/centroidal_state_measured"]}
    # closed loop: every tick's reference starts at the state measured at that time
    for _, reference in data["/centroidal_reference"]:
        state = measured[time_from_msg(reference.header.stamp)]
        assert np.allclose(xyz_of(reference.com), xyz_of(state.com), atol=1e-6)


def test_lpg_killed_in_single_support_restarts_from_the_measured_state(tmp_path):
    options = RunOptions(scenario=_plan(tmp_path), rate=RATE, horizon=1.5, bag=str(tmp_path / "bag"),
                         closed_loop=True, sim=True, domain_id=domain_id_for(65))
    with SteppedPipeline(options) as pipeline:
        sequence = pipeline.submit_scenario(options.scenario)
        start = time.perf_counter()
        while pipeline.time_s < 0.8 - 1e-9:  # 0.2 s into the first single support (0.6-1.4 s)
            pipeline.tick()
        killed_at = pipeline.time_s
        build_s = pipeline.restart_lpg(outage_s=0.5)
        first = pipeline.tick()
        restarted = pipeline.lpg
        pipeline.run_plan(progress=False)
        result = sim_result(pipeline, time.perf_counter() - start)
        bag = pipeline.close()
    print(f"lpg rebuilt in {build_s:.2f} s wall; outage {first.time_s - killed_at:.2f} s of sim time")
    print(result.format())
    assert first.ok and first.plan_id == sequence.plan_id
    assert first.time_s == pytest.approx(killed_at + 0.5, abs=1e-6)
    assert restarted.done and all(r.ok for r in restarted.reports if r.published)
    assert result.survived and result.metrics.max_foot_slip < 0.02 and result.metrics.max_com_error < 0.05
    references = [m for _, m in read_messages(bag, ["/centroidal_reference"])["/centroidal_reference"]]
    stamps = np.array([time_from_msg(m.header.stamp) for m in references])
    # no reference during the outage; the first one after it starts at the measured CoM
    assert not np.any((stamps > killed_at + 1e-9) & (stamps < first.time_s - 1e-9))
    measured = {time_from_msg(m.header.stamp): m for _, m in
                read_messages(bag, ["/centroidal_state_measured"])["/centroidal_state_measured"]}
    after = references[int(np.flatnonzero(np.isclose(stamps, first.time_s))[0])]
    assert np.allclose(xyz_of(after.com), xyz_of(measured[time_from_msg(after.header.stamp)].com), atol=1e-6)
