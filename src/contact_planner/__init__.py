"""Contact planning (the paper's stage a), ROS-free: terrain surfaces and a
goal in, a contact plan that ``contact_sequence`` admits out."""

from .planner import (ContactPlanResult, PlannedStep, PlannerSettings, PlanningError, SurfacePlanner,
                      Timing)
from .reach import ReachPolytope, RobotReach
from .terrain import Surface, Terrain, TerrainError, box_top, make_surface, make_terrain

__all__ = ["ContactPlanResult", "PlannedStep", "PlannerSettings", "PlanningError", "ReachPolytope",
           "RobotReach", "Surface", "SurfacePlanner", "Terrain", "TerrainError", "Timing", "box_top",
           "make_surface", "make_terrain"]
