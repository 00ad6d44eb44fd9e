"""``bag plot`` on a real stepped run with a plan switch and idle time after
it: the PNGs are sane images, and the data behind them (time span, switch
markers, effector forces, torque ratios, IK errors) equal what the test
derives from the bag's raw messages and the URDF on its own."""

from __future__ import annotations

import xml.etree.ElementTree as ElementTree

import numpy as np
import pytest

from pipeline_fixtures import SHORT_PLAN, domain_id_for, lpg_msgs

from centroidal_lpg.bag.__main__ import main
from centroidal_lpg.bag.check import BagData, Bounds, check_ik_angular_momentum, check_ik_com
from centroidal_lpg.bag.plots import (effector_forces, friction_limits, joint_group, plan_switches,
                                      read_plot_data, time_span, torque_ratios)
from centroidal_lpg.bag.reader import read_messages

pytestmark = pytest.mark.ros

RATE = 10.0
IDLE_S = 3.0
"""Clock time after the last plan, recorded but not plotted [s]."""
FIGURES = ["com_path.png", "solve_time.png", "contact_forces.png", "ik_tracking.png", "torque_ratios.png",
           "joints.png"]


def stamp(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """Two steps at 10 Hz; at t = 0.3 s a standing plan replaces them from the
    right foot's touch-down (0.8 s, the bridging rule) for 0.5 s; then 3 s of
    clock with no plan. Returns (bag, plan ids)."""
    from centroidal_lpg.run import RunOptions, SteppedPipeline

    folder = tmp_path_factory.mktemp("plot_run")
    plan = folder / "two_steps.yaml"
    plan.write_text(SHORT_PLAN)
    options = RunOptions(scenario=str(plan), rate=RATE, horizon=1.0, bag=str(folder / "bag"),
                         domain_id=domain_id_for(57))
    standing = lpg_msgs.ContactPlan(robot="talos", phases=[lpg_msgs.ContactPhase(duration=0.5, contacts=[
        lpg_msgs.ContactPatch(effector="left_sole"), lpg_msgs.ContactPatch(effector="right_sole")])])
    standing.phases[0].contacts[0].placement.position.y = 0.085
    standing.phases[0].contacts[1].placement.position.x = 0.1
    standing.phases[0].contacts[1].placement.position.y = -0.085
    with SteppedPipeline(options) as pipeline:
        first = pipeline.submit_scenario(str(plan))
        for _ in range(4):
            pipeline.tick()
        second = pipeline.contact_sequence.submit(standing)
        assert first is not None and second is not None
        pipeline.settle()
        pipeline.run_plan(progress=False)
        pipeline.set_time(pipeline.time_s + IDLE_S)  # the recorder lives on: what a served bag has
        pipeline.settle()
        bag = pipeline.close()
    return bag, [first.plan_id, second.plan_id]


@pytest.fixture(scope="module")
def raw(run):
    bag, _ = run
    return read_messages(bag, ["/centroidal_reference", "/contact_sequence", "/lpg/status", "/joint_states",
                               "/clock"])


def test_cli_writes_every_figure_as_a_sane_png(run, tmp_path, capsys):
    from PIL import Image

    bag, _ = run
    assert main(["plot", str(bag), "--out", str(tmp_path)]) == 0
    printed = capsys.readouterr().out.split()
    assert printed == [str(tmp_path / name) for name in FIGURES]
    for name in FIGURES:
        with Image.open(tmp_path / name) as image:
            image.verify()
        with Image.open(tmp_path / name) as image:
            width, height = image.size
            assert 500 <= width <= 2500 and 300 <= height <= 2500, (name, image.size)
            pixels = np.asarray(image.convert("L"))
            assert pixels.std() > 5, f"{name} is almost uniform"


def test_time_span_is_first_reference_to_the_last_plan_end(run, raw):
    bag, ids = run
    references = [m for _, m in raw["/centroidal_reference"]]
    last = [m for _, m in raw["/contact_sequence"] if m.plan_id == ids[-1]][-1]
    end = stamp(last) + sum(phase.duration for phase in last.phases)
    start, stop = time_span(read_plot_data(bag))
    assert start == pytest.approx(stamp(references[0]), abs=1e-9)
    assert stop == pytest.approx(end, abs=1e-9)
    assert stop == pytest.approx(1.3, abs=1e-6)  # touch-down at 0.8 s + the 0.5 s standing plan
    # the idle clock was recorded: trimming is not a no-op
    assert raw["/clock"][-1][0] * 1e-9 > stop + IDLE_S - 0.5


def test_switch_markers_are_the_plan_activations(run, raw):
    bag, ids = run
    ticks = sorted(stamp(m) for _, m in raw["/lpg/status"] if m.source == "lpg")
    expected = []
    for plan_id in ids:
        sequence = [m for _, m in raw["/contact_sequence"] if m.plan_id == plan_id][-1]
        # the lpg activates a plan at its first tick at or after the plan's start
        expected.append((min(t for t in ticks if t >= stamp(sequence) - 1e-9), plan_id))
    switches = plan_switches(read_plot_data(bag))
    assert [s.plan_id for s in switches] == [plan_id for _, plan_id in expected]
    assert [s.time_s for s in switches] == pytest.approx([t for t, _ in expected], abs=1e-9)
    assert expected[1][0] == pytest.approx(0.8)


def test_force_series_are_the_recorded_point_forces_summed(run, raw):
    bag, _ = run
    references = [m for _, m in raw["/centroidal_reference"]]
    series = {s.effector: s for s in effector_forces(read_plot_data(bag))}
    assert set(series) == {"left_sole", "right_sole"}
    for effector, s in series.items():
        totals = np.zeros((len(references), 3))
        for k, msg in enumerate(references):
            for contact in msg.contacts:
                if contact.effector == effector:
                    totals[k] = np.sum([[p.force.x, p.force.y, p.force.z] for p in contact.points], axis=0)
        in_contact = np.array([any(c.effector == effector for c in m.contacts) for m in references])
        np.testing.assert_allclose(s.time_s, [stamp(m) for m in references], atol=1e-12)
        np.testing.assert_allclose(s.magnitude, np.linalg.norm(totals, axis=1), rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(s.normal, totals[:, 2], rtol=1e-12, atol=1e-9)  # flat ground: normal = z
        assert np.all(np.isnan(s.friction_use[~in_contact]))
        assert np.all(np.isfinite(s.friction_use[in_contact]))
        assert np.nanmax(s.friction_use) <= friction_limits()["OCP cone"] + 1e-6
    assert not all(np.all(s.normal > 0) for s in series.values())  # a foot swings


def test_torque_ratios_are_efforts_over_the_urdf_limits(run, raw):
    from centroidal_lpg.robot import example_robot_data_dir

    bag, _ = run
    urdf = example_robot_data_dir() / "talos_data/robots/talos_reduced.urdf"
    limits = {joint.get("name"): float(joint.find("limit").get("effort"))
              for joint in ElementTree.parse(urdf).getroot().iter("joint") if joint.find("limit") is not None}
    states = [m for _, m in raw["/joint_states"]]
    groups = torque_ratios(read_plot_data(bag))
    assert [g.group for g in groups] == ["legs", "arms", "torso and head"]
    assert sorted(name for g in groups for name in g.joints) == sorted(states[0].name)
    for group in groups:
        np.testing.assert_allclose(group.time_s, [stamp(m) for m in states], atol=1e-12)
        for k, name in enumerate(group.joints):
            column = list(states[0].name).index(name)
            expected = [abs(m.effort[column]) / limits[name] for m in states]
            np.testing.assert_allclose(group.ratio[:, k], expected, rtol=1e-12)
    assert joint_group("FL_HFE") == "legs" and joint_group("gripper_left_joint") == "arms"


def test_ik_errors_drawn_are_the_checkers(run):
    from centroidal_lpg.bag.check import ik_angular_momentum_errors, ik_com_errors

    bag, _ = run
    data = BagData.read(bag)
    com, _ = ik_com_errors(data)
    momentum, _ = ik_angular_momentum_errors(data)
    bounds = Bounds.from_yaml()
    assert len(com) == len(read_messages(bag, ["/joint_states"])["/joint_states"]) > 10
    assert max(e for _, e in com) == check_ik_com(data, bounds).worst.value
    assert len(momentum) == check_ik_angular_momentum(data, bounds).samples > 10
