"""The `ros2 topic pub` lines of docs/ros_pipeline.md are valid YAML for the
message definitions (filled as ros2 topic pub does: unknown keys fail) and
describe plans the contact_sequence node accepts."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
import yaml

from pipeline_fixtures import lpg_msgs

from centroidal_lpg.contacts import validate_sequence
from centroidal_lpg.nodes.conversions import message_from_dict, plan_from_msg
from centroidal_lpg.robot import load_robot_config

DOC = Path(__file__).resolve().parents[1] / "docs" / "ros_pipeline.md"
COMMAND = re.compile(r'^ros2 topic pub --once contact_plan lpg_msgs/msg/ContactPlan "(.*)"$', re.M)


def examples() -> list[str]:
    return COMMAND.findall(DOC.read_text())


def test_the_doc_has_both_forms():
    assert len(examples()) == 2


@pytest.mark.parametrize("index", [0, 1])
def test_doc_example_fills_a_contact_plan_and_validates(index):
    data = yaml.safe_load(examples()[index])
    assert isinstance(data, dict)
    msg = message_from_dict(lpg_msgs.ContactPlan, data)
    robot = load_robot_config(msg.robot)
    sequence = validate_sequence(plan_from_msg(msg, robot, 1), tuple(robot.effectors), robot.reach,
                                 robot.default_friction)
    if index == 0:  # compact: 3 steps -> initial + 3 x (swing + support)
        assert not msg.phases and len(msg.steps) == 3 and len(sequence.phases) == 7
        assert sequence.duration == pytest.approx(0.6 + 2 * (0.8 + 0.25) + 0.8 + max(0.25, 0.8))
    else:
        assert [p.effectors for p in sequence.phases] == [("left_sole", "right_sole"), ("left_sole",),
                                                          ("left_sole", "right_sole")]
        assert sequence.phases[2].contacts[1].friction_coefficient == 0.5
        assert sequence.phases[0].contacts[0].friction_coefficient == robot.default_friction


def test_a_typo_in_the_doc_example_would_fail():
    data = yaml.safe_load(examples()[1].replace("friction_coefficient", "friction"))
    with pytest.raises(KeyError, match="friction"):
        message_from_dict(lpg_msgs.ContactPlan, data)
