"""The whole pipeline in one process with stepped sim time: the bag reads
back with rosbags and mcap, every public topic has its expected count, one
plan_id runs through every output, the recorded references satisfy the
centroidal dynamics, a bad plan mid-run changes nothing and a replacement
plan takes over at the first tick at or after its start, which the
bridging rule puts at the end of the step in progress."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline_fixtures import SHORT_PLAN, domain_id_for, lpg_msgs  # noqa: F401

pytest.importorskip("centroidal_lpg.mpc", reason="the receding-horizon module (lead's OCP issue) has not landed")

from centroidal_lpg.bag.analysis import dynamics_residuals, summarize_bag  # noqa: E402
from centroidal_lpg.bag.reader import read_messages, stream_mcap, topics  # noqa: E402
from centroidal_lpg.robot import load_robot  # noqa: E402
from centroidal_lpg.run import RunOptions, SteppedPipeline  # noqa: E402

pytestmark = pytest.mark.ros
RATE = 10.0
PUBLIC = ["/contact_sequence", "/centroidal_trajectory", "/centroidal_reference", "/lpg/status"]
IK_TOPICS = ["/joint_states", "/joint_trajectory", "/ik/centroidal_state", "/ik/base_pose", "/ik/base_twist",
             "/ik/base_accel"]


def stamp_s(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    folder = tmp_path_factory.mktemp("pipeline")
    plan = folder / "two_steps.yaml"
    plan.write_text(SHORT_PLAN)
    options = RunOptions(scenario=str(plan), rate=RATE, horizon=1.5, bag=str(folder / "bag"),
                         domain_id=domain_id_for(3))
    with SteppedPipeline(options) as pipeline:
        sequence = pipeline.submit_scenario(str(plan))
        assert sequence is not None
        pipeline.run_plan(progress=False)
        ik = pipeline.ik
        ik_steps = (ik.steps - ik.failures) if ik else 0
        bag = pipeline.close()
    return bag, sequence, ik_steps


def test_bag_reads_back_with_rosbags_and_mcap(recorded):
    bag, _, _ = recorded
    by_topic = {t.topic: t.count for t in topics(bag)}
    for topic in PUBLIC + ["/rosout", "/clock"]:
        assert by_topic.get(topic, 0) > 0, topic
    from mcap.reader import make_reader

    with open(next(bag.glob("*.mcap")), "rb") as stream:
        summary = make_reader(stream).get_summary()
    counts = {summary.channels[cid].topic: n for cid, n in summary.statistics.channel_message_counts.items()}
    assert {t: counts[t] for t in by_topic} == by_topic
    streamed = sum(1 for _ in stream_mcap(next(bag.glob("*.mcap"))))
    assert streamed == sum(by_topic.values())


def test_every_public_topic_has_its_expected_count(recorded):
    bag, sequence, ik_steps = recorded
    ticks = int(np.floor(sequence.duration * RATE + 1e-9)) + 1
    by_topic = {t.topic: t.count for t in topics(bag)}
    assert by_topic["/contact_sequence"] == 1
    assert by_topic["/centroidal_reference"] == ticks
    assert by_topic["/centroidal_trajectory"] == ticks
    statuses = [m for _, m in read_messages(bag, ["/lpg/status"])["/lpg/status"]]
    assert sum(m.source == "lpg" for m in statuses) == ticks
    assert sum(m.source == "contact_sequence" for m in statuses) == 1
    for topic in IK_TOPICS:
        assert by_topic.get(topic, 0) == ik_steps, topic


def test_the_bag_passes_every_check_of_the_verifier(recorded, capsys):
    """bag check, every bound of config/check.yaml, on the recorded run at 10 Hz: the
    whole body moved by the planned forces (base rows), its CoM and L on the plan's,
    torques in limits. Between references the IK sub-steps on the tick's horizon (with a
    constant-rate extrapolation instead, 100 ms of it missed the base rows by 20 N)."""
    from centroidal_lpg.bag.__main__ import main as bag_main
    from centroidal_lpg.bag.check import BagData, Bounds, run_checks

    bag, _, _ = recorded
    code = bag_main(["check", str(bag)])
    out = capsys.readouterr().out
    assert code == 0, out
    by_name = {r.name: r for r in run_checks(BagData.read(bag), Bounds.from_yaml())}
    for name in ("ik_com", "ik_angular_momentum", "whole_body_force", "whole_body_torque", "joint_effort"):
        assert by_name[name].status == "pass" and by_name[name].samples > 10, by_name[name]


def test_time_is_injected_receive_times_are_the_tick_times(recorded):
    bag, _, _ = recorded
    references = read_messages(bag, ["/centroidal_reference"])["/centroidal_reference"]
    receive = np.array([t for t, _ in references]) * 1e-9
    stamps = np.array([stamp_s(m) for _, m in references])
    assert np.allclose(stamps, np.arange(len(stamps)) / RATE, atol=1e-9)
    assert np.allclose(receive, stamps, atol=1e-9)


def test_one_plan_id_through_every_output(recorded):
    bag, sequence, _ = recorded
    data = read_messages(bag, PUBLIC + ["/ik/centroidal_state"])
    ids = {m.plan_id for topic in PUBLIC + ["/ik/centroidal_state"] for _, m in data.get(topic, [])}
    assert ids == {sequence.plan_id}
    assert all(k.plan_id == sequence.plan_id for _, m in data["/centroidal_trajectory"] for k in m.knots)
    assert all(m.active_plan_id == sequence.plan_id for _, m in data["/lpg/status"])


def test_recorded_references_satisfy_the_centroidal_dynamics(recorded):
    bag, _, _ = recorded
    references = [m for _, m in read_messages(bag, ["/centroidal_reference"])["/centroidal_reference"]]
    mass = load_robot("talos").mass
    residual = dynamics_residuals(references, mass)
    # m (c'' - g) = sum f, within 0.1 % of the weight
    assert np.abs(residual).max() < 1e-3 * mass * 9.81
    for msg in references:
        assert all(np.isfinite([p.force.x, p.force.y, p.force.z]).all() for c in msg.contacts for p in c.points)
        assert msg.contacts, "a reference without contacts"


def test_horizon_starts_at_the_reference_and_is_finite(recorded):
    bag, _, _ = recorded
    data = read_messages(bag, ["/centroidal_reference", "/centroidal_trajectory"])
    for (_, reference), (_, horizon) in zip(data["/centroidal_reference"], data["/centroidal_trajectory"]):
        first = horizon.knots[0]
        assert stamp_s(first) == pytest.approx(stamp_s(reference), abs=1e-9)
        assert np.allclose([first.com.x, first.com.y, first.com.z],
                           [reference.com.x, reference.com.y, reference.com.z], atol=1e-9)
        times = [stamp_s(k) for k in horizon.knots]
        assert np.all(np.diff(times) > 0)
        assert all(np.isfinite([k.com.x, k.com.y, k.com.z]).all() for k in horizon.knots)


def test_summary_reports_solve_times_and_counts(recorded):
    bag, sequence, _ = recorded
    summary = summarize_bag(bag)
    assert len(summary.solve_times_s) == int(np.floor(sequence.duration * RATE + 1e-9)) + 1
    assert np.all(summary.solve_times_s > 0)
    text = summary.format("test")
    assert "median" in text and str(bag) in text and "/centroidal_reference" in text


@pytest.mark.slow
def test_bad_plan_mid_run_changes_nothing_and_the_newest_plan_replaces_the_old(tmp_path):
    plan = tmp_path / "two_steps.yaml"
    plan.write_text(SHORT_PLAN)
    options = RunOptions(scenario=str(plan), rate=RATE, horizon=1.0, bag=str(tmp_path / "bag"),
                         domain_id=domain_id_for(4))
    bad = lpg_msgs.ContactPlan(phases=[lpg_msgs.ContactPhase(duration=-1.0)])
    with SteppedPipeline(options, with_ik=False) as pipeline:
        first = pipeline.submit_scenario(str(plan))
        for _ in range(4):
            pipeline.tick()
        assert pipeline.contact_sequence.submit(bad) is None
        for _ in range(2):
            assert pipeline.tick().plan_id == first.plan_id
        # replacement, at t = 0.6 s in the right foot's swing: double support for 0.6 s where the robot
        # will stand after the touch-down at 0.8 s (left foot at x = 0, right at 0.1)
        replacement = lpg_msgs.ContactPlan(robot="talos", phases=[lpg_msgs.ContactPhase(duration=0.6, contacts=[
            lpg_msgs.ContactPatch(effector="left_sole"), lpg_msgs.ContactPatch(effector="right_sole")])])
        replacement.phases[0].contacts[0].placement.position.y = 0.085
        replacement.phases[0].contacts[1].placement.position.x = 0.1
        replacement.phases[0].contacts[1].placement.position.y = -0.085
        # two plans between two ticks: only the newest is used
        skipped = pipeline.contact_sequence.submit(replacement)
        replacement.phases[0].duration = 0.5
        second = pipeline.contact_sequence.submit(replacement)
        assert skipped is not None and second is not None and second.plan_id == skipped.plan_id + 1
        pipeline.settle()
        assert pipeline.lpg._pending is not None and pipeline.lpg._pending[0].plan_id == second.plan_id
        switch_time = pipeline.lpg._pending[1]
        assert switch_time == pytest.approx(0.8)  # the touch-down, not the tick of the submission (0.6 s)
        pipeline.run_plan(progress=False)
        bag = pipeline.close()
    data = read_messages(bag, ["/centroidal_reference", "/lpg/status", "/contact_sequence"])
    ids = [m.plan_id for _, m in data["/centroidal_reference"]]
    switch = int(round(switch_time * RATE))
    assert ids == [first.plan_id] * switch + [second.plan_id] * (len(ids) - switch)
    references = [m for _, m in data["/centroidal_reference"]]
    assert stamp_s(references[switch]) == pytest.approx(switch_time)
    # the new plan starts from the old reference state: the CoM moves continuously
    jump = np.linalg.norm([references[switch].com.x - references[switch - 1].com.x,
                           references[switch].com.y - references[switch - 1].com.y,
                           references[switch].com.z - references[switch - 1].com.z])
    assert jump < 0.05
    errors = [m for _, m in data["/lpg/status"]
              if m.level == lpg_msgs.SolverStatus.ERROR and m.source == "contact_sequence"]
    assert [(m.error_reason, m.error_phase, m.error_field, m.active_plan_id) for m in errors] == \
        [("bad_duration", 0, "duration", first.plan_id)]
    assert [m.plan_id for _, m in data["/contact_sequence"]] == [first.plan_id, skipped.plan_id, second.plan_id]
    assert references[-1].header.stamp.sec + references[-1].header.stamp.nanosec * 1e-9 == \
        pytest.approx(stamp_s(data["/contact_sequence"][-1][1]) + 0.5)


@pytest.mark.slow
def test_two_stepped_runs_record_identical_references(tmp_path):
    plan = tmp_path / "two_steps.yaml"
    plan.write_text(SHORT_PLAN)
    runs = []
    for k in range(2):
        options = RunOptions(scenario=str(plan), rate=RATE, horizon=1.0, bag=str(tmp_path / f"bag{k}"),
                             domain_id=domain_id_for(5 + k), max_ticks=8)
        with SteppedPipeline(options, with_ik=False) as pipeline:
            pipeline.submit_scenario(str(plan))
            pipeline.run_plan(progress=False)
            bag = pipeline.close()
        runs.append([(t, m.com.x, m.com.y, m.com.z, m.com_acceleration.x, m.com_acceleration.z)
                     for t, m in read_messages(bag, ["/centroidal_reference"])["/centroidal_reference"]])
    assert len(runs[0]) == 8 and runs[0] == runs[1]


@pytest.mark.slow
def test_closed_loop_replans_from_the_newest_measured_state(tmp_path):
    from centroidal_lpg.nodes.common import QOS_STREAM
    from centroidal_lpg.nodes.conversions import time_to_msg

    plan = tmp_path / "two_steps.yaml"
    plan.write_text(SHORT_PLAN)
    options = RunOptions(scenario=str(plan), rate=RATE, horizon=1.0, bag=str(tmp_path / "bag"),
                         domain_id=domain_id_for(7), closed_loop=True)
    with SteppedPipeline(options, with_ik=False) as pipeline:
        pipeline.submit_scenario(str(plan))
        first = pipeline.tick()
        assert first.ok
        reference = pipeline.lpg.active.last.state_at(0.1)
        publisher = pipeline.runner.create_publisher(lpg_msgs.CentroidalState, "centroidal_state_measured",
                                                     QOS_STREAM)
        measured = lpg_msgs.CentroidalState(plan_id=first.plan_id)
        measured.header.stamp = time_to_msg(0.1)
        measured.com.x, measured.com.y, measured.com.z = (float(v) for v in reference.com + [0.0, 0.01, 0.0])
        import time

        deadline = time.monotonic() + 30
        while pipeline.lpg._measured is None:  # newest measured state reaches the node
            assert time.monotonic() < deadline
            publisher.publish(measured)
            time.sleep(0.05)
        pipeline.tick()
        bag = pipeline.close()
    references = [m for _, m in read_messages(bag, ["/centroidal_reference"])["/centroidal_reference"]]
    # the horizon starts from the measured state (1 cm to the left of the open-loop plan)
    assert [references[1].com.x, references[1].com.y, references[1].com.z] == \
        pytest.approx([measured.com.x, measured.com.y, measured.com.z], abs=1e-6)
