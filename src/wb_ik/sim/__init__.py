"""Physics simulation of the whole-body plans in MuJoCo (ROS-free).

- :mod:`.model`: MuJoCo model from the robot's URDF (free joint, sole boxes,
  torque motors at the URDF limits) and the (qpos, qvel) <-> (q, v) maps.
- :mod:`.simulator`: stepping, measured joint / base / centroidal state,
  contact wrenches, external pushes.
- :mod:`.controller`: inverse-dynamics QP tracking the IK's references and
  the planned contact forces.
"""

from .controller import ControllerSettings, ControlOutput, TrackingController, WholeBodyReference, standing_forces
from .model import MujocoRobot, SimSettings, build_mujoco_robot
from .simulator import ContactWrench, MeasuredState, Push, Simulator

__all__ = [
    "ContactWrench", "ControlOutput", "ControllerSettings", "MeasuredState", "MujocoRobot", "Push",
    "SimSettings", "Simulator", "TrackingController", "WholeBodyReference", "build_mujoco_robot",
    "standing_forces",
]
