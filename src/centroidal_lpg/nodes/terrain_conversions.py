"""Messages of the contact planner: Terrain <-> contact_planner.Terrain, a
planned plan -> ContactPlan (compact form)."""

from __future__ import annotations

from typing import Sequence

from builtin_interfaces.msg import Time as TimeMsg
from lpg_msgs.msg import ContactPlan, ContactSurface, Footstep
from lpg_msgs.msg import Terrain as TerrainMsg

from contact_planner import ContactPlanResult, Terrain, make_terrain

from .conversions import patch_to_msg, point_msg, pose_msg, xyz_of


def terrain_from_msg(msg: TerrainMsg, effectors: Sequence[str] | None = None) -> Terrain:
    """The validated terrain of a message.

    Raises:
        TerrainError: What is wrong, where (``surfaces[i]...``) and why.
    """
    return make_terrain([{"vertices": [xyz_of(v) for v in s.vertices], "friction": s.friction,
                          "effectors": list(s.effectors), "name": s.name} for s in msg.surfaces], effectors)


def terrain_to_msg(terrain: Terrain, frame_id: str = "world") -> TerrainMsg:
    """The Terrain message of a terrain."""
    msg = TerrainMsg(surfaces=[ContactSurface(name=s.name, vertices=[point_msg(v) for v in s.vertices_world],
                                              friction=float(s.friction), effectors=list(s.effectors))
                               for s in terrain.surfaces])
    msg.header.frame_id = frame_id
    return msg


def plan_to_msg(result: ContactPlanResult, frame_id: str = "world", stamp: TimeMsg | None = None) -> ContactPlan:
    """The ContactPlan (compact form: start, steps, the plan's durations) of a planned plan."""
    t = result.timing
    msg = ContactPlan(robot=result.robot, initial_duration=t.initial, swing_duration=t.swing,
                      support_duration=t.support, final_duration=t.final,
                      start=[patch_to_msg(p) for p in result.start],
                      steps=[Footstep(effector=s.effector, placement=pose_msg(s.patch.position_world,
                                                                              s.patch.rotation_world),
                                      friction_coefficient=float(s.patch.friction_coefficient))
                             for s in result.steps])
    msg.header.frame_id = frame_id
    if stamp is not None:
        msg.header.stamp = stamp
    return msg
