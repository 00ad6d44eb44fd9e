"""`make serve`'s entry point as a user drives it: started as a process, plans
published from this process while it runs, every plan answered once, bad
plans refused without a node dying, a killed lpg reported and restarted with
the IK back within 1 cm, a burst of 1000 plans answered, parameters set and
refused, and SIGINT leaving a complete bag that an independent reader (the
``mcap`` library and its ROS 2 decoder) reads back with every published plan.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from pipeline_fixtures import domain_id_for, lpg_msgs, stop_serve

import rclpy  # noqa: E402
from rcl_interfaces.msg import Parameter as ParameterMsg  # noqa: E402
from rcl_interfaces.msg import ParameterType, ParameterValue  # noqa: E402
from rcl_interfaces.srv import SetParameters  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402

from centroidal_lpg.nodes.common import QOS_PLAN, QOS_STREAM  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.slow]
RATE = 20.0
START_S = 600.0  # the first start on a machine compiles nothing here, but a loaded CI machine is slow


def _wait(condition, what: str, timeout_s: float = 60.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.02)


def _patch(effector: str, y: float) -> lpg_msgs.ContactPatch:
    patch = lpg_msgs.ContactPatch(effector=effector)
    patch.placement.position.y = y
    patch.placement.orientation.w = 1.0
    return patch


def stepping_in_place(plan_id: int, steps: int) -> lpg_msgs.ContactPlan:
    """TALOS lifts and puts back each foot in turn, ``steps`` times (ends where it starts)."""
    plan = lpg_msgs.ContactPlan(robot="talos", plan_id=plan_id, initial_duration=0.6, swing_duration=0.6,
                                support_duration=0.3, final_duration=0.8)
    plan.start = [_patch("left_sole", 0.085), _patch("right_sole", -0.085)]
    for k in range(steps):
        name, y = ("right_sole", -0.085) if k % 2 == 0 else ("left_sole", 0.085)
        step = lpg_msgs.Footstep(effector=name)
        step.placement.position.y = y
        step.placement.orientation.w = 1.0
        plan.steps.append(step)
    return plan


def bad(plan_id: int) -> list[tuple[lpg_msgs.ContactPlan, str]]:
    """Plans that once killed a node or silently stopped the robot, and the refusal each gets."""
    cases = []
    plan = stepping_in_place(plan_id, 2)
    plan.robot = "r" * 300
    cases.append((plan, "string_too_long"))
    plan = stepping_in_place(plan_id + 1, 2)
    plan.robot = "../../config/robots/talos"
    cases.append((plan, "unknown_robot"))
    plan = stepping_in_place(plan_id + 2, 2)
    plan.start[0].friction_coefficient = 1e9
    cases.append((plan, "bad_friction"))
    plan = stepping_in_place(plan_id + 3, 2)
    plan.steps[0].placement.orientation.x, plan.steps[0].placement.orientation.w = 1.0, 0.0
    cases.append((plan, "bad_normal"))
    plan = stepping_in_place(plan_id + 4, 2)
    plan.start[0].placement.position.x = 0.6
    cases.append((plan, "stance_mismatch"))
    plan = stepping_in_place(plan_id + 5, 2)
    plan.swing_duration = 1e-9
    cases.append((plan, "short_duration"))
    plan = stepping_in_place(plan_id + 6, 2)
    plan.robot = "solo12"
    cases.append((plan, "wrong_robot"))
    return cases


def children(pid: int) -> dict[int, str]:
    """Direct children of ``pid`` and their command lines."""
    found = {}
    for task in Path(f"/proc/{pid}/task").iterdir():
        for child in (task / "children").read_text().split():
            cmdline = Path(f"/proc/{child}/cmdline").read_bytes().replace(b"\0", b" ").decode()
            found[int(child)] = cmdline
    return found


class Lines:
    """The serve process's stdout, read on a thread."""

    def __init__(self, process: subprocess.Popen) -> None:
        self.lines: list[str] = []
        self._thread = threading.Thread(target=self._read, args=(process,), daemon=True)
        self._thread.start()

    def _read(self, process: subprocess.Popen) -> None:
        for line in process.stdout:
            self.lines.append(line.rstrip())

    def having(self, text: str) -> list[str]:
        return [line for line in self.lines if text in line]


def _set(node, client, name: str, value: float):
    request = SetParameters.Request(parameters=[ParameterMsg(name=name, value=ParameterValue(
        type=ParameterType.PARAMETER_DOUBLE, double_value=value))])
    future = client.call_async(request)
    _wait(future.done, f"the answer to setting {name}", 30)
    return future.result().results[0]


def test_serve_answers_every_plan_survives_faults_and_records_everything(tmp_path):
    domain = domain_id_for(80)
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    bag_request = tmp_path / "bag"
    serve = subprocess.Popen([sys.executable, "-m", "centroidal_lpg.serve", "--rate", str(RATE), "--horizon", "1.0",
                              "--live-port", "0", "--bag", str(bag_request)],
                             env=env, stdout=subprocess.PIPE, text=True)
    output = Lines(serve)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    user = rclpy.create_node("user", context=context)
    answers: dict[int, list] = {}
    statuses: list = []
    references: list = []

    def on_status(msg) -> None:
        statuses.append(msg)
        if msg.source == "contact_sequence":
            answers.setdefault(msg.plan_id, []).append(msg)
    user.create_subscription(lpg_msgs.SolverStatus, "lpg/status", on_status, QOS_STREAM)
    user.create_subscription(lpg_msgs.CentroidalState, "centroidal_reference", references.append, QOS_STREAM)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(user)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    sent: list[int] = []
    try:
        _wait(lambda: output.having("serve: ready for plans") or serve.poll() is not None, "the ready line", START_S)
        assert serve.poll() is None, "\n".join(output.lines[-30:])
        nodes_before = children(serve.pid)
        assert len(nodes_before) == 5

        # like `ros2 topic pub --once`: publish the moment one subscriber matches, then leave
        once = rclpy.create_node("once", context=context)
        publisher = once.create_publisher(lpg_msgs.ContactPlan, "contact_plan", QOS_PLAN)
        _wait(lambda: publisher.get_subscription_count() >= 1, "contact_plan's subscriber")
        walk = stepping_in_place(11, 12)
        publisher.publish(walk)
        sent.append(11)
        _wait(lambda: 11 in answers, "the answer to the first plan")
        assert [a.error_reason for a in answers[11]] == ["accepted"], answers[11][0].message
        once.destroy_node()

        plans = user.create_publisher(lpg_msgs.ContactPlan, "contact_plan", QOS_PLAN)
        _wait(lambda: plans.get_subscription_count() >= 1, "contact_plan's subscriber")
        for plan, reason in bad(100):
            plans.publish(plan)
            sent.append(plan.plan_id)
            _wait(lambda: plan.plan_id in answers, f"the answer to {reason}")
            assert [a.error_reason for a in answers[plan.plan_id]] == [reason], answers[plan.plan_id][0].message
            assert answers[plan.plan_id][0].level == lpg_msgs.SolverStatus.ERROR
            assert answers[plan.plan_id][0].active_plan_id == 11
        assert children(serve.pid).keys() == nodes_before.keys(), "a bad plan killed a node"

        # the lpg dies mid-walk: reported, restarted, and the walk goes on
        _wait(lambda: any(r.plan_id == 11 for r in references[-5:]), "the walk's references", 120)
        lpg_pid = next(pid for pid, cmd in nodes_before.items() if "lpg_node" in cmd)
        os.kill(lpg_pid, signal.SIGKILL)
        killed = time.monotonic()
        _wait(lambda: output.having("node lpg died"), "the death report", 30)
        _wait(lambda: any(s.source == "serve" and s.error_reason == "node_died" for s in statuses),
              "the death on lpg/status", 30)
        _wait(lambda: output.having("node lpg restarted"), "the restart", START_S)
        restart_ns = time.time_ns()  # the nodes' ROS clock is the system clock
        restarted = len(references)
        _wait(lambda: len(references) > restarted + RATE, "references of the restarted lpg", 120)
        assert time.monotonic() - killed < START_S
        assert children(serve.pid).keys() - nodes_before.keys(), "the lpg was not restarted"
        walk_end = [a for a in answers[11]][0]
        _wait(lambda: any(s.source == "lpg" and s.plan_id == 11 and s.plan_time + 1 / RATE > s.plan_duration
                          for s in statuses[-20:]), "the end of the walk", walk_end.plan_duration + 60)

        # a burst of 1000 plans: each gets exactly one answer
        burst = range(2000, 3000)
        for plan_id in burst:
            plans.publish(stepping_in_place(plan_id, 2))
        sent.extend(burst)
        _wait(lambda: all(p in answers for p in burst), "an answer to every plan of the burst", 300)
        kinds = [answers[p][0].error_reason for p in burst]
        assert set(kinds) <= {"accepted", "superseded"} and kinds[-1] == "accepted"

        # parameters: a valid set applied, a bad one refused with its reason
        client = user.create_client(SetParameters, "/lpg/set_parameters")
        _wait(lambda: client.service_is_ready(), "the lpg's parameter service")
        assert _set(user, client, "rate", 10.0).successful
        refused = _set(user, client, "rate", -5.0)
        assert not refused.successful and "rate" in refused.reason
        time.sleep(2.0)  # a few ticks at the new rate
    finally:
        try:
            stop_serve(serve, 25)
        finally:
            executor.shutdown()
            spinner.join(timeout=5)
            user.destroy_node()
            context.try_shutdown()
    assert serve.returncode == 0
    assert not any("died" in line and "lpg" not in line for line in output.lines), output.having("died")
    assert all(len(answers[p]) == 1 for p in sent), [p for p in sent if len(answers.get(p, [])) != 1]
    bags = [Path(m.group(1)) for line in output.lines if (m := re.match(r"serve: bag (.*)", line))]
    assert len(bags) == 1 and (bags[0] / "metadata.yaml").is_file()

    # an independent reader: the mcap library and its ROS 2 decoder
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    recorded_plans, ik_coms, reference_coms = [], {}, {}
    for path in sorted(bags[0].glob("*.mcap")):
        with open(path, "rb") as stream:
            reader = make_reader(stream, decoder_factories=[DecoderFactory()])
            for _, channel, _, msg in reader.iter_decoded_messages(
                    topics=["/contact_plan/received", "/ik/centroidal_state", "/centroidal_reference"]):
                stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec if channel.topic != \
                    "/contact_plan/received" else None
                if channel.topic == "/contact_plan/received":
                    recorded_plans.append(msg.plan_id)
                else:
                    com = np.array([msg.com.x, msg.com.y, msg.com.z])
                    (ik_coms if channel.topic == "/ik/centroidal_state" else reference_coms)[stamp] = com
    assert sorted(recorded_plans) == sorted(sent)  # every plan, as received, once
    # the IK followed every reference, across the plan switches of the burst and the restart
    missing = [s for s in reference_coms if s not in ik_coms]
    assert len(reference_coms) > 100 and not missing, f"{len(missing)} of {len(reference_coms)} without IK"
    # and within 1 s of the restarted lpg's first reference it is back within 1 cm of the reference (from that
    # reference, not from the restart line: the node may wait for the robot's state, and a loaded machine is slow)
    back = min(s for s in reference_coms if s > restart_ns)
    after = [np.linalg.norm(ik_coms[s] - com) for s, com in reference_coms.items() if back <= s <= back + 10**9]
    assert after and min(after) < 0.01, after
