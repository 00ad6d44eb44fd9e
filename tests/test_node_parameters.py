"""The lpg and ik nodes' ROS parameters (issue 18): descriptors with
descriptions and ranges, refused sets with their reason, accepted ones
applied where the nodes' docstrings say, and --params-file."""

from __future__ import annotations

import math
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import yaml

from pipeline_fixtures import domain_id_for, rclpy

from centroidal_lpg.nodes.parameters import IK_GAINS, contact_sequence_specs, lpg_specs
from centroidal_lpg.ocp import OcpSettings

pytestmark = pytest.mark.ros
EXAMPLE = Path(__file__).resolve().parents[1] / "config" / "params" / "example.yaml"


def wait_for(condition, what: str, timeout_s: float = 30.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.01)


@pytest.fixture(scope="module")
def context():
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id_for(73))
    yield context
    rclpy.try_shutdown(context=context)


@pytest.fixture(scope="module")
def lpg(context):
    """One lpg node (an OCP build) for the module, ticked by the test; its
    executor spins in a thread to deliver the sequences published to it."""
    from rclpy.executors import MultiThreadedExecutor
    from rclpy.parameter import Parameter

    from centroidal_lpg.nodes.common import QOS_LATCHED
    from centroidal_lpg.nodes.lpg_node import LpgNode
    from lpg_msgs.msg import ContactSequence as ContactSequenceMsg

    node = LpgNode(context=context, parameter_overrides=[Parameter("use_timer", value=False),
                                                         Parameter("horizon", value=1.0)])
    sender = rclpy.create_node("plan_sender", context=context)
    node.publish_plan = sender.create_publisher(ContactSequenceMsg, "contact_sequence", QOS_LATCHED).publish
    executor = MultiThreadedExecutor(num_threads=2, context=context)
    executor.add_node(node)
    executor.add_node(sender)
    thread = threading.Thread(target=executor.spin, daemon=True)
    thread.start()
    yield node
    executor.shutdown()
    sender.destroy_node()
    node.destroy_node()


def activate(lpg, plan_id: int, time_s: float):
    """Publish the flat walk as plan ``plan_id`` starting at ``time_s`` and
    tick until the node runs it; the tick's report."""
    from centroidal_lpg.nodes.conversions import sequence_to_msg
    from centroidal_lpg.scenario import load_scenario

    lpg.publish_plan(sequence_to_msg(load_scenario("flat_walk", plan_id=plan_id).sequence, time_s, "world"))
    deadline = time.monotonic() + 30.0
    while True:
        report = lpg.tick(time_s)
        if report.plan_id == plan_id:
            return report
        assert time.monotonic() < deadline, f"plan {plan_id} never became active"
        time.sleep(0.05)


def test_lpg_parameters_have_descriptions_and_ranges(lpg):
    specs = {spec.name: spec for spec in lpg_specs(OcpSettings.from_yaml())}
    weights = [name for name in specs if name.startswith("ocp.weight_")]
    assert len(weights) == 7 and "ocp.weight_proxy" in weights
    descriptors = dict(zip(specs, lpg.describe_parameters(list(specs))))
    for name, descriptor in descriptors.items():
        assert descriptor.description, name
    assert "[Hz]" in descriptors["rate"].description and "next tick" in descriptors["rate"].description
    assert "[s]" in descriptors["horizon"].description
    rate = descriptors["rate"].floating_point_range[0]
    assert (rate.from_value, rate.to_value) == (0.0, 1000.0)
    weight = descriptors["ocp.weight_proxy"].floating_point_range[0]
    assert weight.from_value == 0.0 and math.isinf(weight.to_value)
    assert "forces|wrench" in descriptors["control"].additional_constraints
    assert all(descriptors[name].read_only for name in ("robot", "closed_loop", "compiled", "use_timer"))
    assert not descriptors["rate"].read_only and not descriptors["ocp.weight_proxy"].read_only


@pytest.mark.parametrize("name,value,reason", [
    # out of the descriptor's range: rclpy's reason, before the node's check
    ("rate", -5.0, ("rate", "-5.0")),
    ("horizon", 30.0, ("horizon", "30.0")),
    ("ocp.weight_proxy", -1.0, ("ocp.weight_proxy", "-1.0")),
    ("ocp.weight_proxy", float("nan"), ("ocp.weight_proxy", "nan")),
    # in the descriptor's closed range, refused by the node
    ("rate", 0.0, ("rate must be in (0, 1000] Hz, got 0.0",)),
    ("horizon", 0.0, ("horizon must be in (0, 10] s, got 0.0",)),
    ("ocp.weight_proxy", float("inf"), ("ocp.weight_proxy must be in [0, inf), got inf",)),
    ("control", "foo", ("control must be forces|wrench, got 'foo'",)),
    ("rate", 50, ("expected 'Type.DOUBLE'",)),  # an integer for a float parameter (write 50.0)
    ("robot", "solo12", ("read-only", "robot")),
    ("use_timer", True, ("read-only", "use_timer")),
])
def test_lpg_refuses_a_bad_value_with_the_reason_and_keeps_the_old_one(lpg, name, value, reason):
    from rclpy.parameter import Parameter

    before, requested = lpg.get_parameter(name).value, lpg._requested
    result, = lpg.set_parameters([Parameter(name, value=value)])
    assert not result.successful
    assert all(part in result.reason for part in reason), result.reason
    assert lpg.get_parameter(name).value == before and lpg._requested == requested


def test_rate_applies_at_once(lpg):
    from rclpy.parameter import Parameter

    result, = lpg.set_parameters([Parameter("rate", value=50.0)])
    assert result.successful, result.reason
    assert lpg.rate == 50.0 and lpg._ticks.rate_hz == 50.0  # and the missed-rate watch
    lpg.set_parameters([Parameter("rate", value=100.0)])


def test_horizon_control_and_weights_apply_at_the_next_plan_activation(lpg):
    from rclpy.parameter import Parameter

    shipped = OcpSettings.from_yaml()
    first = activate(lpg, 1, 0.0)
    assert first.ok
    running = lpg._mpc(lpg.robot_name)
    assert (running.horizon_s, running.settings.weight_proxy) == (1.0, shipped.weight_proxy)
    other = "forces" if shipped.control == "wrench" else "wrench"
    results = lpg.set_parameters([Parameter("horizon", value=1.5), Parameter("ocp.weight_proxy", value=3.0),
                                  Parameter("control", value=other)])
    assert all(result.successful for result in results), [result.reason for result in results]
    # the running plan keeps the receding horizon it was activated with
    assert lpg.tick(0.1).ok
    assert lpg._mpc(lpg.robot_name) is running
    assert (lpg.horizon, lpg.control, lpg.settings.weight_proxy) == (1.0, shipped.control, shipped.weight_proxy)
    second = activate(lpg, 2, 0.2)
    assert second.ok
    new = lpg._mpc(lpg.robot_name)
    assert new is not running and new.horizon_s == 1.5
    assert (new.settings.weight_proxy, new.settings.control) == (3.0, other)
    assert new.ocp.settings is new.settings
    assert (lpg.horizon, lpg.control, lpg.settings.weight_proxy) == (1.5, other, 3.0)
    # every other weight stays config/ocp.yaml's
    assert new.settings.weight_angular_momentum == shipped.weight_angular_momentum


def test_a_fresh_node_has_the_shipped_defaults_and_retimes_its_timer_at_a_new_rate(context):
    from rclpy.parameter import Parameter

    from centroidal_lpg.nodes.lpg_node import LpgNode

    # never spun: the timer never fires, only its period is looked at
    node = LpgNode(context=context, parameter_overrides=[Parameter("horizon", value=1.0)])
    try:
        shipped = OcpSettings.from_yaml()
        assert node.settings == shipped  # the OCP built at start: config/ocp.yaml's
        assert node.get_parameter("control").value == shipped.control
        assert node.get_parameter("ocp.weight_proxy").value == shipped.weight_proxy
        assert node._timer.timer_period_ns == 10_000_000
        result, = node.set_parameters([Parameter("rate", value=50.0)])
        assert result.successful, result.reason
        assert node._timer.timer_period_ns == 20_000_000
    finally:
        node.destroy_node()


def test_a_params_file_loads_into_the_lpg_node(context, tmp_path):
    from rclpy.exceptions import InvalidParameterValueException

    from centroidal_lpg.nodes.lpg_node import LpgNode

    path = tmp_path / "lpg.yaml"
    path.write_text(yaml.safe_dump({"lpg": {"ros__parameters": {
        "use_timer": False, "horizon": 1.0, "rate": 20.0, "ocp": {"weight_proxy": 4.0}}}}))
    node = LpgNode(context=context, cli_args=["--ros-args", "--params-file", str(path)])
    try:
        assert (node.rate, node.horizon) == (20.0, 1.0)
        assert node.get_parameter("ocp.weight_proxy").value == 4.0
        assert node.settings.weight_proxy == 4.0  # the OCP built at start has it
    finally:
        node.destroy_node()
    path.write_text(yaml.safe_dump({"lpg": {"ros__parameters": {"use_timer": False, "horizon": 0.0}}}))
    with pytest.raises(InvalidParameterValueException, match=r"horizon must be in \(0, 10\] s"):
        LpgNode(context=context, cli_args=["--ros-args", "--params-file", str(path)])


def test_the_docs_table_every_parameter():
    from wb_ik import IkSettings

    from centroidal_lpg.nodes.parameters import ik_gain_specs, ik_node_specs

    text = (Path(__file__).resolve().parents[1] / "docs" / "ros_pipeline.md").read_text()
    table = text[text.index("## Parameters"):text.index("## Publishing a plan by hand")]
    specs = lpg_specs(OcpSettings.from_yaml()) + ik_node_specs() + ik_gain_specs(IkSettings.from_yaml()) \
        + contact_sequence_specs(OcpSettings.from_yaml())
    assert [spec.name for spec in specs if f"`{spec.name}`" not in table] == []


def test_lpg_command_line_flags_override_only_what_they_name():
    from centroidal_lpg.nodes.lpg_node import parse_args

    # an argparse default would override a --params-file value (rclpy: overrides win)
    assert parse_args(["--ros-args", "--params-file", "f.yaml"]) == ({}, ["--ros-args", "--params-file", "f.yaml"])
    assert parse_args(["--rate", "50", "--closed-loop"])[0] == {"rate": 50.0, "closed_loop": True}


def test_contact_sequence_follows_the_lpg_horizon_and_control_and_applies_its_start_delay(lpg, context):
    """Admission checks a plan against the OCP that will run it: the lpg's horizon and control, read at
    start and followed on /parameter_events; its own start_delay applies to the next plan."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from centroidal_lpg.nodes.contact_sequence_node import ContactSequenceNode

    lpg.set_parameters([Parameter("horizon", value=1.0), Parameter("control", value="wrench")])
    node = ContactSequenceNode(context=context, parameter_overrides=[Parameter("horizon", value=2.0)])
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    thread = threading.Thread(target=executor.spin, daemon=True)
    thread.start()
    try:
        wait_for(lambda: node.horizon == 1.0, "the lpg's horizon, read at start")
        intervals = node.intervals
        assert lpg.set_parameters([Parameter("horizon", value=1.5)])[0].successful
        wait_for(lambda: node.horizon == 1.5, "the lpg's new horizon, from /parameter_events")
        assert node.get_parameter("horizon").value == 1.5 and node.intervals > intervals
        assert lpg.set_parameters([Parameter("control", value="forces")])[0].successful
        wait_for(lambda: node.control == "forces" and node.cone_check is None, "the lpg's control")
        assert node.set_parameters([Parameter("start_delay", value=0.5)])[0].successful
        assert node.start_delay == 0.5
        refused = node.set_parameters([Parameter("start_delay", value=-1.0)])[0]
        assert not refused.successful and "start_delay" in refused.reason and node.start_delay == 0.5
        # a refused lpg value never reaches it (the lpg refuses it first)
        assert not lpg.set_parameters([Parameter("horizon", value=0.0)])[0].successful
        time.sleep(0.5)
        assert node.horizon == 1.5
    finally:
        lpg.set_parameters([Parameter("horizon", value=1.0), Parameter("control", value="wrench")])
        executor.shutdown()
        node.destroy_node()


# --------------------------------------------------------------------- ik
@pytest.fixture(scope="module")
def ik(context):
    from centroidal_lpg.nodes.ik_node import IkNode

    node = IkNode(context=context)
    yield node
    node.destroy_node()


def test_ik_declares_its_gains_with_ranges(ik):
    from wb_ik import IkSettings

    shipped = IkSettings.from_yaml()
    names = [f"ik.{section}.{gain}" for section, gains in IK_GAINS.items() for gain in gains]
    descriptors = dict(zip(names, ik.describe_parameters(names)))
    for name, descriptor in descriptors.items():
        section, gain = name.split(".")[1:]
        assert descriptor.description and not descriptor.read_only, name
        assert ik.get_parameter(name).value == getattr(getattr(shipped, section), gain)
    assert "[1/s^2]" in descriptors["ik.com.kp"].description
    assert descriptors["ik.com.kp"].floating_point_range[0].from_value == 0.0
    assert descriptors["ik.contact.projection_iterations"].integer_range[0].to_value == 10
    assert ik.describe_parameter("ik_config").read_only
    assert ik.describe_parameter("max_step").floating_point_range[0].to_value == 0.1


def test_ik_gains_apply_from_the_next_step_and_bad_ones_are_refused(ik):
    from rclpy.parameter import Parameter

    results = ik.set_parameters([Parameter("ik.com.kp", value=300.0), Parameter("ik.swing.weight", value=5e3),
                                 Parameter("max_step", value=0.01), Parameter("rate", value=50.0)])
    assert all(result.successful for result in results), [result.reason for result in results]
    assert ik.rate == 50.0 and ik._references.rate_hz == 50.0
    # WholeBodyIk.step reads these settings at its start
    assert (ik.ik.settings.com.kp, ik.ik.settings.swing.weight, ik.max_step) == (300.0, 5e3, 0.01)
    assert ik.ik.settings.com.kd == ik.settings.com.kd  # the other gains untouched
    for name, value, reason in [("ik.com.kp", -1.0, "-1.0"), ("ik.posture.weight", float("nan"), "nan"),
                                ("max_step", 0.0, "max_step must be in (0, 0.1] s, got 0.0"),
                                ("rate", -5.0, "-5.0"), ("ik.contact.projection_iterations", 11, "11"),
                                ("robot", "solo12", "read-only")]:
        result, = ik.set_parameters([Parameter(name, value=value)])
        assert not result.successful and reason in result.reason and name in result.reason, result.reason
    assert ik.ik.settings.com.kp == 300.0


def test_ik_node_process_loads_the_example_params_file_and_answers_a_remote_set():
    """``python -m centroidal_lpg.nodes.ik_node --ros-args --params-file
    config/params/example.yaml``, asked over the parameter services as
    ``ros2 param get/set`` do."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    example = yaml.safe_load(EXAMPLE.read_text())["/**/ik"]["ros__parameters"]
    domain = domain_id_for(74)
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    process = subprocess.Popen([sys.executable, "-m", "centroidal_lpg.nodes.ik_node", "--ros-args",
                                "--params-file", str(EXAMPLE)], env=env)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    node = rclpy.create_node("parameter_asker", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        client = AsyncParameterClient(node, "ik")
        assert client.wait_for_services(timeout_sec=60.0), "the ik node's parameter services never came up"

        def answer(future):
            executor.spin_until_future_complete(future, timeout_sec=10.0)
            assert future.done()
            return future.result()

        got = answer(client.get_parameters(["rate", "ik.com.kp"])).values
        assert (got[0].double_value, got[1].double_value) == (example["rate"], example["ik"]["com"]["kp"])
        results = answer(client.set_parameters([Parameter("rate", value=-5.0),
                                                Parameter("ik.com.kp", value=350.0)])).results
        assert not results[0].successful and "-5.0" in results[0].reason
        assert results[1].successful
        assert answer(client.get_parameters(["ik.com.kp"])).values[0].double_value == 350.0
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        process.terminate()
        process.wait(timeout=30)
