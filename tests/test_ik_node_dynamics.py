"""The ik node publishes the inverse dynamics' torques (joint_states.effort,
joint_trajectory effort) and the whole-body centroidal rates, and WARNs on
lpg/status, naming the limit, when a step has no dynamically feasible forces."""

from __future__ import annotations

import dataclasses

import numpy as np

import pipeline_fixtures  # noqa: F401  (skips without rclpy and the built lpg_msgs)


def run_references(ros, node, count: int):
    """Feed the first ``count`` references of a quasi-static TALOS walk to ``node``
    and collect, on the ``ros`` graph, what it publishes on joint_states,
    ik/centroidal_state and lpg/status."""
    from lpg_msgs.msg import CentroidalState as CentroidalStateMsg
    from lpg_msgs.msg import SolverStatus
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory

    from centroidal_lpg.nodes.common import (QOS_STREAM, TOPIC_IK_STATE, TOPIC_JOINT_STATES,
                                             TOPIC_JOINT_TRAJECTORY, TOPIC_STATUS)
    from centroidal_lpg.nodes.conversions import contact_points_world, sequence_to_msg, state_to_msg
    from centroidal_lpg.robot import load_robot
    from wb_ik.motions import talos_flat_walk
    from wb_ik.reference import quasi_static_reference

    robot = load_robot("talos")
    sequence = talos_flat_walk()
    reference = quasi_static_reference(robot, sequence)
    listener = ros.node("ik_listener")
    received = {"joint_states": [], "trajectory": [], "state": [], "status": []}
    listener.create_subscription(JointState, TOPIC_JOINT_STATES, received["joint_states"].append, QOS_STREAM)
    listener.create_subscription(JointTrajectory, TOPIC_JOINT_TRAJECTORY, received["trajectory"].append, QOS_STREAM)
    listener.create_subscription(CentroidalStateMsg, TOPIC_IK_STATE, received["state"].append, QOS_STREAM)
    listener.create_subscription(SolverStatus, TOPIC_STATUS, received["status"].append, QOS_STREAM)
    for _ in range(20):  # discovery
        ros.executor.spin_once(timeout_sec=0.05)
    start = 100.0
    node._on_sequence(sequence_to_msg(sequence, start, "world"))
    for k in range(count):
        state = reference.state_at(0.01 * k)
        node.on_reference(state_to_msg(state, start, sequence.plan_id, "world",
                                       contact_points_world(sequence, robot.config, state.time)))
    ros.spin_until(lambda: len(received["joint_states"]) >= count and len(received["state"]) >= count,
                   f"{count} joint states and centroidal states", timeout_s=10.0)
    return robot, reference, received


def test_joint_states_and_trajectory_carry_the_torques(ros):
    from centroidal_lpg.nodes.ik_node import IkNode

    node = IkNode(context=ros.context)
    try:
        robot, reference, received = run_references(ros, node, 10)
    finally:
        node.destroy_node()
    states, trajectories = received["joint_states"], received["trajectory"]
    assert len(states) == 10 and len(trajectories) == 10
    effort_limit = np.array(robot.model.effortLimit[6:])
    for joint_state, trajectory in zip(states, trajectories):
        effort = np.array(joint_state.effort)
        assert effort.shape == (len(joint_state.name),) and np.all(np.isfinite(effort))
        np.testing.assert_array_equal(np.array(trajectory.points[0].effort), effort)
        assert np.all(np.abs(effort) <= effort_limit + 0.05)
    # standing on bent knees: the knees carry the weight
    knees = [k for k, name in enumerate(states[0].name) if name in ("leg_left_4_joint", "leg_right_4_joint")]
    assert np.all(np.abs(np.array(states[-1].effort)[knees]) > 10.0)
    # the centroidal rates: m c'' and dL/dt of the whole body (a quasi-static start: small, not all zero)
    accelerations = np.array([[m.com_acceleration.x, m.com_acceleration.y, m.com_acceleration.z]
                              for m in received["state"]])
    assert np.all(np.isfinite(accelerations)) and np.abs(accelerations).max() > 0.0
    assert not [s for s in received["status"] if s.error_reason == "dynamics_infeasible"]


def test_an_infeasible_step_warns_at_once_naming_the_joint(ros):
    from lpg_msgs.msg import SolverStatus

    from centroidal_lpg.nodes.ik_node import IkNode

    node = IkNode(context=ros.context)
    node.dynamics.limits = dataclasses.replace(node.dynamics.limits, effort=np.full(len(node.joint_names), 1e-3))
    try:
        _, _, received = run_references(ros, node, 5)
    finally:
        node.destroy_node()
    warnings = [s for s in received["status"] if s.error_reason == "dynamics_infeasible"]
    # at once, then once a second per limit (the 5 references span 0.04 s)
    assert len(warnings) == len({s.error_field for s in warnings}) >= 1
    first = warnings[0]
    assert first.level == SolverStatus.WARN and first.source == "ik"
    kind, joint = first.error_field.split(":")
    assert kind == "torque" and joint in first.message and "effort limit" in first.message
    assert len(received["joint_states"]) == 5  # the motion is still published
