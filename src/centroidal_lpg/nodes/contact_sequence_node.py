"""contact_sequence node: admits contact plans (a scenario file at start, or
messages on ``contact_plan``), times them, publishes them on
``contact_sequence`` (reliable, transient_local, depth 1).

It is the only subscriber of ``contact_plan``, so a publisher that sends
once as soon as it matches a subscriber (``ros2 topic pub --once``) always
reaches it; each plan is republished as received, byte for byte, on
``contact_plan/received`` for the recorder.

Every received plan gets exactly one answer on ``lpg/status`` (source
``contact_sequence``, ``plan_id`` = the plan's own id, or the assigned one):

* ``OK``, ``error_reason = accepted``: published, starts at ``plan_time``'s
  origin given in the message (``header.stamp`` of the ContactSequence);
* ``ERROR``, ``error_reason`` = why, with ``error_phase`` / ``error_field``;
  the running plan stays active;
* ``WARN``, ``error_reason = superseded``: a newer valid plan arrived in the
  same batch (plans are taken in batches every 20 ms); the message names it.

Admission (:mod:`centroidal_lpg.admission`): bounded message size, counts
and strings first, then the plan's form, then the running suite's rules,
then the bridging rule: a plan starts where the robot stands.

Timing rule: a plan asks to start at the node's clock when it is admitted
plus ``start_delay``, or at its own ``header.stamp`` when that is later;
the bridging rule may move the start later (to the end of a step in
progress). The lpg node switches to it at its first tick at or after that
stamp. The running plan's start follows the lpg's ``lpg/status`` (stamp
minus ``plan_time``): a plan the lpg resumed after an outage runs later
than it was sent, and a next plan is bridged on that timeline.
"""

from __future__ import annotations

import collections
import dataclasses
import sys
import threading
import traceback

from rcl_interfaces.msg import ParameterEvent, SetParametersResult
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import qos_profile_parameter_events
from rclpy.clock import Clock, ClockType
from rclpy.serialization import deserialize_message
from lpg_msgs.msg import ContactPlan, SolverStatus
from lpg_msgs.msg import ContactSequence as ContactSequenceMsg

from ..admission import AdmissionLimits, ConeCheck, RunningPlan, admit, bridge
from ..contacts import ContactSequence
from ..exceptions import ConfigError, PlanError
from ..mpc import horizon_intervals
from ..ocp import OcpSettings
from ..ocp.settings import CONTROLS
from ..robot import load_robot_config
from ..scenario import scenario_data, sequence_from_dict
from .common import (CountingNode, QOS_LATCHED, QOS_PLAN, QOS_STREAM, TOPIC_PLAN, TOPIC_PLAN_RECEIVED,
                     TOPIC_SEQUENCE, TOPIC_STATUS, now_s, plan_error_status, status_msg)
from .parameters import contact_sequence_specs, declare, refusal
from .conversions import check_plan_bounds, plan_from_msg, sequence_to_msg, time_from_msg

SOURCE = "contact_sequence"
BATCH_PERIOD_S = 0.02
"""How often queued plans are admitted [s] (steady clock, sim time or not)."""
RESUME_TOLERANCE_S = 1e-3
"""A running plan whose start, as the lpg reports it, is later by more has been resumed [s]."""
FOLLOWED = ("horizon", "control")
"""The lpg's parameters that admission depends on."""
BATCH_SIZE = 64
"""Most plans admitted in one batch: the subscription keeps being served in a flood."""


class ContactSequenceNode(CountingNode):
    """Admits contact plans and publishes them as timed sequences.

    Parameters (ROS, declared with descriptions and ranges by
    :func:`.parameters.contact_sequence_specs`, validated on set): robot,
    scenario, world_frame and lpg_node (read-only); start_delay [s];
    horizon [s] and control, which follow the lpg node's parameters (read
    from its parameter service at start, then from ``/parameter_events``)
    so that admission checks a plan against the OCP that will run it.
    """

    def __init__(self, **node_options) -> None:
        super().__init__("contact_sequence", **node_options)
        self.settings = OcpSettings.from_yaml()
        self._specs = contact_sequence_specs(self.settings)
        self.add_on_set_parameters_callback(self._check_parameters)
        values = declare(self, self._specs)
        self.robot_name, self.world_frame = str(values["robot"]), str(values["world_frame"])
        self.lpg_node = str(values["lpg_node"])
        scenario = str(values["scenario"])
        self.robot = load_robot_config(self.robot_name)
        self.limits = AdmissionLimits()
        self._apply(values)
        self.add_post_set_parameters_callback(
            lambda parameters: self._apply({parameter.name: parameter.value for parameter in parameters}))
        self.sequence_publisher = self.create_publisher(ContactSequenceMsg, TOPIC_SEQUENCE, QOS_LATCHED)
        self.status_publisher = self.create_publisher(SolverStatus, TOPIC_STATUS, QOS_STREAM)
        self.received_publisher = self.create_publisher(ContactPlan, TOPIC_PLAN_RECEIVED, QOS_PLAN)
        self._queue: collections.deque[bytes] = collections.deque()
        self._lock = threading.Lock()
        # the subscription keeps its own group: a long batch never holds it up (multi-threaded executors)
        self.create_subscription(ContactPlan, TOPIC_PLAN, self._on_plan, QOS_PLAN, raw=True,
                                 callback_group=MutuallyExclusiveCallbackGroup())
        self.create_timer(BATCH_PERIOD_S, self.admit_queued, clock=Clock(clock_type=ClockType.STEADY_TIME))
        # the lpg decides when a plan runs: a plan it resumed after an outage runs later than it was sent
        self.create_subscription(SolverStatus, TOPIC_STATUS, self._on_status, QOS_STREAM)
        self.create_subscription(ParameterEvent, "/parameter_events", self._on_parameter_event,
                                 qos_profile_parameter_events)
        self._lpg_parameters = AsyncParameterClient(self, self.lpg_node)
        self._lpg_query = self.create_timer(1.0, self._query_lpg)
        self.running: RunningPlan | None = None
        self.accepted = 0
        self.rejected: list[PlanError] = []
        self.received = 0
        self._used_ids: set[int] = set()
        self._next_id = 1
        if scenario:
            self.submit_scenario(scenario)

    # --- parameters ------------------------------------------------------------

    def _check_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        reason = refusal(self._specs, {parameter.name: parameter.value for parameter in parameters})
        return SetParametersResult(successful=not reason, reason=reason)

    def _apply(self, values: dict) -> None:
        """Take set values (validated) into use: they hold from the next plan admitted."""
        if "start_delay" in values:
            self.start_delay = float(values["start_delay"])
        if "horizon" in values:
            self.horizon = float(values["horizon"])
            self.intervals = horizon_intervals(self.settings, self.horizon)
        if "control" in values:
            self.control = str(values["control"])
            self.cone_check = ConeCheck(self.robot, self.settings.cwc_alpha) if self.control == "wrench" else None

    def _follow_lpg(self, values: dict) -> None:
        changes = [Parameter(name, value=value) for name, value in values.items()
                   if name in FOLLOWED and value != self.get_parameter(name).value]
        for result, change in zip(self.set_parameters(changes), changes):
            if not result.successful:  # the lpg refuses what this node refuses: a mismatch of versions
                self.get_logger().warning(f"cannot follow {self.lpg_node}'s {change.name}: {result.reason}")

    def _query_lpg(self) -> None:
        """At start, the lpg's current values (it may run a params file this node did not get)."""
        if not self._lpg_parameters.services_are_ready():
            return
        self._lpg_query.cancel()
        future = self._lpg_parameters.get_parameters(list(FOLLOWED))

        def done(future) -> None:
            response = future.result()
            if response is not None and len(response.values) == len(FOLLOWED):
                self._follow_lpg({name: parameter_value_to_python(value)
                                  for name, value in zip(FOLLOWED, response.values)})
        future.add_done_callback(done)

    def _on_parameter_event(self, msg: ParameterEvent) -> None:
        if msg.node == self.lpg_node:
            self._follow_lpg({parameter.name: parameter_value_to_python(parameter.value)
                              for parameter in [*msg.new_parameters, *msg.changed_parameters]})

    @property
    def active(self) -> ContactSequence | None:
        """The last admitted sequence."""
        return self.running.sequence if self.running else None

    # --- input ----------------------------------------------------------------

    def _on_plan(self, data: bytes) -> None:
        self.received_publisher.publish(data)  # recorded exactly as received, before anything else
        with self._lock:
            self._queue.append(data)

    def _on_status(self, msg: SolverStatus) -> None:
        """Follow the running plan's start as the lpg runs it (bridging a next plan needs it)."""
        running = self.running
        if msg.source != "lpg" or running is None or msg.plan_id != running.sequence.plan_id \
                or msg.active_plan_id != msg.plan_id:
            return
        start_s = time_from_msg(msg.header.stamp) - msg.plan_time
        if start_s > running.start_s + RESUME_TOLERANCE_S:
            self.running = dataclasses.replace(running, start_s=start_s)
            self.get_logger().info(f"plan {msg.plan_id} resumed by the lpg {start_s - running.start_s:.3f} s "
                                   "later than planned")

    def admit_queued(self) -> None:
        """Admit up to BATCH_SIZE queued plans: the newest valid one is
        accepted, the other valid ones are superseded by it."""
        with self._lock:
            batch = [self._queue.popleft() for _ in range(min(BATCH_SIZE, len(self._queue)))]
        valid: list[tuple[ContactSequence, float]] = []
        for data in batch:
            try:
                self.received += 1
                decided = self._decide_raw(data)
            except Exception as error:  # noqa: BLE001  (no message kills the node)
                self.get_logger().error(traceback.format_exc())
                self._reject(PlanError("internal_error", f"admission raised {error!r}"), 0)
                continue
            if decided is not None:
                valid.append(decided)
        for sequence, _ in valid[:-1]:
            self._supersede(sequence, valid[-1][0].plan_id)
        if valid:
            self._publish(*valid[-1])

    def _decide_raw(self, data: bytes) -> tuple[ContactSequence, float] | None:
        if len(data) > self.limits.max_message_bytes:
            self._reject(PlanError("message_too_large", f"the plan is {len(data)} bytes, at most "
                                   f"{self.limits.max_message_bytes} accepted"), 0)
            return None
        return self._decide(deserialize_message(data, ContactPlan))

    def submit(self, msg: ContactPlan) -> ContactSequence | None:
        """Admit a ContactPlan now (in-process callers); None when refused."""
        decided = self._decide(msg)
        if decided is None:
            return None
        self._publish(*decided)
        return decided[0]

    def submit_scenario(self, name: str) -> ContactSequence | None:
        """Load a scenario (name or YAML path) and admit it like a received plan."""
        try:
            data = scenario_data(name)
            if str(data.get("robot", self.robot_name)) != self.robot_name:
                raise PlanError("wrong_robot", f"this suite runs {self.robot_name}, not {data.get('robot')}",
                                field="robot")
            decided = self._admitted(sequence_from_dict(data, 0), 0, 0.0)
        except PlanError as error:
            self._reject(error, 0)
            return None
        self._publish(*decided)
        return decided[0]

    # --- admission ------------------------------------------------------------

    def _decide(self, msg: ContactPlan) -> tuple[ContactSequence, float] | None:
        """The admitted sequence and its start [s], or None (the refusal is answered)."""
        requested = int(msg.plan_id)
        try:
            check_plan_bounds(msg, self.limits, self.robot_name, self.world_frame)
            if requested in self._used_ids:
                raise PlanError("duplicate_plan_id", f"plan id {requested} was already accepted; use a new id "
                                "or 0 (the node assigns one)", field="plan_id")
            sequence = plan_from_msg(msg, self.robot, 0)
            return self._admitted(sequence, requested, time_from_msg(msg.header.stamp))
        except PlanError as error:
            self._reject(error, requested)
            return None

    def _admitted(self, sequence: ContactSequence, requested_id: int,
                  not_before_s: float) -> tuple[ContactSequence, float]:
        sequence = admit(sequence, self.robot, self.limits, self.horizon, self.intervals, self.cone_check)
        start_s = bridge(self.running, sequence, max(now_s(self) + self.start_delay, not_before_s), self.limits)
        plan_id = requested_id or self._next_id
        self._next_id = max(self._next_id, plan_id) + 1
        self._used_ids.add(plan_id)
        return ContactSequence(sequence.robot, sequence.phases, plan_id), start_s

    # --- answers --------------------------------------------------------------

    def _publish(self, sequence: ContactSequence, start_s: float) -> None:
        previous = self.running
        self.sequence_publisher.publish(sequence_to_msg(sequence, start_s, self.world_frame))
        self.running = RunningPlan(sequence, start_s)
        self.accepted += 1
        text = (f"accepted plan {sequence.plan_id}: {sequence.robot}, {len(sequence.phases)} phases, "
                f"{sequence.duration:.3f} s, starts at t = {start_s:.3f} s")
        if previous is not None and previous.start_s + previous.sequence.duration > start_s:
            text += f" (replaces plan {previous.sequence.plan_id} there)"
        self.get_logger().info(text)
        self.status_publisher.publish(status_msg(SOURCE, now_s(self), SolverStatus.OK, plan_id=sequence.plan_id,
                                                 active_plan_id=sequence.plan_id, plan_duration=sequence.duration,
                                                 converged=True, error_reason="accepted", message=text))

    def _supersede(self, sequence: ContactSequence, by: int) -> None:
        text = f"plan {sequence.plan_id} superseded by plan {by}, received right after it"
        self.get_logger().info(text)
        self.status_publisher.publish(status_msg(
            SOURCE, now_s(self), SolverStatus.WARN, plan_id=sequence.plan_id, active_plan_id=by,
            plan_duration=sequence.duration, error_reason="superseded", message=text))

    def _reject(self, error: PlanError, plan_id: int) -> None:
        self.rejected.append(error)
        del self.rejected[:-100]  # a bounded history for tests and people
        active_id = self.running.sequence.plan_id if self.running is not None else 0
        self.get_logger().error(f"refused plan {plan_id}: {error}")
        self.status_publisher.publish(plan_error_status(SOURCE, now_s(self), error, plan_id, active_id))


def main(argv: list[str] | None = None) -> int:
    """Run the node alone: ``python -m centroidal_lpg.nodes.contact_sequence_node``."""
    from .process import flag_parser, given, spin_node

    parser = flag_parser(__doc__)
    parser.add_argument("--robot")
    parser.add_argument("--scenario")
    parser.add_argument("--start-delay", type=float, help="[s]")
    parser.add_argument("--horizon", type=float, help="the lpg's horizon [s] (then followed)")
    parser.add_argument("--control", choices=CONTROLS, help="the lpg's control (then followed)")
    args, ros_args = parser.parse_known_args(argv)
    return spin_node(ContactSequenceNode, ros_args, given(args))


if __name__ == "__main__":
    sys.exit(main())
