"""The bag a pipeline run writes shows the robot: /robot_description, /tf,
/tf_static and the marker topics are recorded and decode with rosbags, and
the TF agrees with Pinocchio's forward kinematics of the recorded joint
states within 1e-9."""

from __future__ import annotations

import pytest

from pipeline_fixtures import SHORT_PLAN, domain_id_for, lpg_msgs  # noqa: F401

pytest.importorskip("centroidal_lpg.mpc", reason="the receding-horizon module (lead's OCP issue) has not landed")
pytest.importorskip("wb_ik", reason="the whole-body IK publishes the joint states")

from centroidal_lpg.robot import load_robot  # noqa: E402
from centroidal_lpg.run import RunOptions, SteppedPipeline  # noqa: E402
from centroidal_lpg.viz.bag import read_scene_bag  # noqa: E402
from viz_fixtures import assert_tf_matches_joint_states  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.slow]
SCENE_TOPICS = ("/robot_description", "/tf", "/tf_static", "/markers/robot", "/markers/terrain",
                "/markers/contacts", "/markers/com", "/markers/forces")


@pytest.fixture(scope="module")
def pipeline_bag(tmp_path_factory):
    folder = tmp_path_factory.mktemp("viz_pipeline")
    plan = folder / "two_steps.yaml"
    plan.write_text(SHORT_PLAN)
    options = RunOptions(scenario=str(plan), rate=10.0, horizon=1.5, bag=str(folder / "bag"),
                         domain_id=domain_id_for(11))
    with SteppedPipeline(options) as pipeline:
        assert pipeline.submit_scenario(str(plan)) is not None
        pipeline.run_plan(progress=False)
        if pipeline.ik is None:
            pytest.skip("the ik node did not start (wb_ik without WholeBodyIk)")
        bag = pipeline.close()
    return bag


def test_pipeline_bag_holds_the_scene_and_every_message_decodes(pipeline_bag):
    from rosbags.highlevel import AnyReader

    with AnyReader([pipeline_bag]) as reader:
        topics = {c.topic: c.msgtype for c in reader.connections}
        for topic in SCENE_TOPICS:
            assert topic in topics, topic
        scene_connections = [c for c in reader.connections if c.topic in SCENE_TOPICS]
        counts: dict[str, int] = {}
        for connection, _, data in reader.messages(connections=scene_connections):
            reader.deserialize(data, connection.msgtype)
            counts[connection.topic] = counts.get(connection.topic, 0) + 1
    assert topics["/tf"] == "tf2_msgs/msg/TFMessage"
    assert counts["/robot_description"] == counts["/tf_static"] == counts["/markers/robot"] == 1
    assert counts["/tf"] > 0 and counts["/markers/com"] > 0


def test_pipeline_tf_matches_pinocchio_of_the_recorded_joint_states(pipeline_bag):
    scene = read_scene_bag(pipeline_bag)
    assert len(scene.tf) == len(scene.joint_states) == len(scene.base_poses) > 0
    assert assert_tf_matches_joint_states(scene, load_robot("talos")) == len(scene.joint_states)
