"""Whole-body motion from a centroidal plan (paper Sec. VI-A), ROS-free.

Swing trajectories for the effectors that break and make contact, and a
second-order (acceleration-level) IK solved as one ProxSuite QP per control
step, which also checks a centroidal plan for whole-body feasibility.
"""

from .exceptions import IkError
from .feasibility import FeasibilityReport, JointLimits
from .ik import IkResult, IkStep, WholeBodyIk
from .settings import IkSettings
from .swing import ContactSchedule, SwingTrajectory

__all__ = ["ContactSchedule", "FeasibilityReport", "IkError", "IkResult", "IkSettings", "IkStep",
           "JointLimits", "SwingTrajectory", "WholeBodyIk"]
