"""MuJoCo model of a robot from its example-robot-data URDF, and the mapping
between MuJoCo's (qpos, qvel) and Pinocchio's (q, v).

The URDF's meshes are dropped: contact with the ground goes through one box
per planar sole (the sole rectangle of ``config/robots/<name>.yaml``) or one
sphere per point effector, which is what walking needs and keeps the contact
solver cheap. The mass and inertia of every link come from the URDF.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass

import mujoco
import numpy as np
import pinocchio as pin

from centroidal_lpg.exceptions import ConfigError
from centroidal_lpg.robot import RobotModel
from centroidal_lpg.scenario import Box

SOLE_THICKNESS = 0.01
"""Thickness of a sole collision box [m]; its bottom face is the sole frame's plane."""

POINT_FOOT_RADIUS = 0.015
"""Radius of the collision sphere of a point effector [m]."""


@dataclass(frozen=True)
class SimSettings:
    """Physics settings of the simulated world.

    Attributes:
        timestep: Physics step [s] (0.002 = 500 Hz).
        ground_friction: Coulomb friction of the ground, the terrain boxes and the
            robot's collision shapes [-].
        armature: Rotor inertia added to every actuated joint [kg m^2]; it
            stands for the reflected motor inertia and keeps the stiff joint
            loop stable. The controller's Pinocchio model gets the same value.
        contact_effectors: Effectors that get a collision geometry (default:
            :func:`link_effectors`, every effector whose frame is a link).
        terrain: Static boxes of the world besides the ground plane (a
            scenario's stairs, stones, handrail), with the ground's friction.
    """

    timestep: float = 0.002
    ground_friction: float = 1.0
    armature: float = 0.05
    contact_effectors: tuple[str, ...] | None = None
    terrain: tuple[Box, ...] = ()


@dataclass(frozen=True)
class MujocoRobot:
    """A compiled MuJoCo model and its index maps to Pinocchio.

    Attributes:
        model: The compiled ``mujoco.MjModel`` (free joint first).
        joint_names: Actuated joints in Pinocchio order.
        qpos_index: For each Pinocchio joint (Pinocchio order), its index in
            ``qpos`` (one DoF per joint), shape (nj,).
        qvel_index: Same for ``qvel``, shape (nj,).
        actuator_index: For each Pinocchio joint, its MuJoCo actuator, shape (nj,).
        effort_limit: URDF torque limits in Pinocchio order [N m], shape (nj,).
        joint_damping: URDF viscous damping in Pinocchio order [N m s/rad].
        sole_geoms: Effector name -> MuJoCo geom id of its collision shape.
        base_body: MuJoCo body id of the floating base.
        terrain_geoms: MuJoCo geom ids of the terrain boxes, in the order of
            ``SimSettings.terrain``.
    """

    model: mujoco.MjModel
    joint_names: tuple[str, ...]
    qpos_index: np.ndarray
    qvel_index: np.ndarray
    actuator_index: np.ndarray
    effort_limit: np.ndarray
    joint_damping: np.ndarray
    sole_geoms: dict[str, int]
    base_body: int
    terrain_geoms: tuple[int, ...] = ()

    def qpos_from_pinocchio(self, q: np.ndarray) -> np.ndarray:
        """MuJoCo ``qpos`` of a Pinocchio configuration (quaternion x,y,z,w ->
        w,x,y,z)."""
        qpos = np.zeros(self.model.nq)
        qpos[:3] = q[:3]
        qpos[3:7] = [q[6], q[3], q[4], q[5]]
        qpos[self.qpos_index] = q[7:]
        return qpos

    def qvel_from_pinocchio(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """MuJoCo ``qvel`` of a Pinocchio velocity: MuJoCo's free joint has
        its linear velocity in the world frame, Pinocchio in the base frame."""
        rotation_base_to_world = _rotation_of_quaternion_xyzw(q[3:7])
        qvel = np.zeros(self.model.nv)
        qvel[:3] = rotation_base_to_world @ v[:3]
        qvel[3:6] = v[3:6]
        qvel[self.qvel_index] = v[6:]
        return qvel

    def pinocchio_from_mujoco(self, qpos: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pinocchio (q, v) of MuJoCo (qpos, qvel)."""
        q = np.empty(7 + len(self.qpos_index))
        q[:3] = qpos[:3]
        q[3:7] = [qpos[4], qpos[5], qpos[6], qpos[3]]
        q[3:7] /= np.linalg.norm(q[3:7])
        q[7:] = qpos[self.qpos_index]
        rotation_base_to_world = _rotation_of_quaternion_xyzw(q[3:7])
        v = np.empty(6 + len(self.qvel_index))
        v[:3] = rotation_base_to_world.T @ qvel[:3]
        v[3:6] = qvel[3:6]
        v[6:] = qvel[self.qvel_index]
        return q, v


def _rotation_of_quaternion_xyzw(quat: np.ndarray) -> np.ndarray:
    rotation = np.empty(9)
    mujoco.mju_quat2Mat(rotation, np.array([quat[3], quat[0], quat[1], quat[2]]))
    return rotation.reshape(3, 3)


def _urdf_without_meshes(urdf_text: str) -> str:
    """URDF with every visual/collision element removed and MuJoCo compiler
    options that keep fixed links (the sole frames) as bodies."""
    root = ET.fromstring(urdf_text)
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for element in link.findall(tag):
                link.remove(element)
    extension = ET.SubElement(root, "mujoco")
    ET.SubElement(extension, "compiler", {"fusestatic": "false", "discardvisual": "true"})
    return ET.tostring(root, encoding="unicode")


def link_effectors(robot: RobotModel, used: tuple[str, ...] = ()) -> tuple[str, ...]:
    """Effectors that get a collision shape: every effector whose frame is a
    link (the soles, point feet), plus those of ``used`` on a joint frame
    (TALOS's grippers, when a plan holds a handrail). Grippers stay out by
    default: a hand that no plan uses would only catch on the terrain."""
    model_pin = robot.model
    return tuple(name for name in robot.config.effectors
                 if model_pin.frames[robot.frame_ids[name]].type != pin.FrameType.JOINT or name in used)


def _effector_body(robot: RobotModel, name: str) -> tuple[str, np.ndarray]:
    """MuJoCo body carrying an effector's frame, and the frame origin in that
    body [m]: the link itself, or for a joint frame the link the joint moves."""
    model_pin = robot.model
    frame = model_pin.frames[robot.frame_ids[name]]
    if frame.type != pin.FrameType.JOINT:
        return frame.name, np.zeros(3)
    for candidate in model_pin.frames:
        if candidate.parentJoint == frame.parentJoint and candidate.type == pin.FrameType.BODY:
            return candidate.name, (candidate.placement.inverse() * frame.placement).translation.copy()
    raise ConfigError(robot.config.name, f"effectors.{name}.frame", f"joint '{frame.name}' moves no link")


def build_mujoco_robot(robot: RobotModel, settings: SimSettings = SimSettings()) -> MujocoRobot:
    """Compile the MuJoCo model of a robot standing on a flat ground at z = 0.

    Adds a free joint on the URDF root, a ground plane, the static terrain
    boxes of ``settings.terrain``, collision shapes on the contact effectors,
    and one torque motor per joint whose range is the URDF effort limit.

    Raises:
        ConfigError: A contact effector's frame is not a body of the model.
    """
    spec = mujoco.MjSpec.from_string(_urdf_without_meshes(robot.config.urdf_path.read_text()))
    spec.option.timestep = settings.timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    base = spec.worldbody.first_body()
    base.add_freejoint(name="root")
    # Position the free-floating base from its own joint, not the URDF origin.
    base.pos = [0.0, 0.0, 0.0]
    friction = [settings.ground_friction, 0.005, 0.0001]
    spec.worldbody.add_geom(name="ground", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 1], friction=friction)
    # Terrain boxes are world geoms: static, and MuJoCo never collides geoms of
    # one body, so boxes that overlap each other or the plane cost nothing.
    terrain_names = []
    for index, box in enumerate(settings.terrain):
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, np.ascontiguousarray(box.rotation_world, dtype=float).reshape(9))
        name = f"terrain_{index}"
        spec.worldbody.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, size=0.5 * np.asarray(box.size),
                                pos=box.center_world, quat=quat, friction=friction)
        terrain_names.append(name)

    model_pin = robot.model
    joint_names = tuple(model_pin.names[i] for i in range(2, model_pin.njoints))
    effectors = settings.contact_effectors
    if effectors is None:
        effectors = link_effectors(robot)
    sole_geom_names: dict[str, str] = {}
    for name in effectors:
        effector = robot.config.effectors[name]
        body_name, offset = _effector_body(robot, name)
        body = spec.body(body_name)
        if body is None:
            raise ConfigError(robot.config.name, f"effectors.{name}.frame", f"'{body_name}' is not a MuJoCo body")
        geom_name = f"{name}_collision"
        if effector.kind == "planar":
            body.add_geom(name=geom_name, type=mujoco.mjtGeom.mjGEOM_BOX,
                          size=[effector.half_length, effector.half_width, SOLE_THICKNESS / 2],
                          pos=[0.0, 0.0, SOLE_THICKNESS / 2], mass=0.0, friction=friction)
        else:
            body.add_geom(name=geom_name, type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[POINT_FOOT_RADIUS, 0, 0],
                          pos=offset, mass=0.0, friction=friction)
        sole_geom_names[name] = geom_name
    for name in joint_names:
        joint = spec.joint(name)
        joint.armature = settings.armature
        # TALOS's URDF puts the same 1 N m dry friction on every joint, a
        # placeholder rather than an identified value: it would only add a
        # dead band to the tracking loop.
        joint.frictionloss = 0.0
        limit = float(model_pin.effortLimit[model_pin.idx_vs[model_pin.getJointId(name)]])
        spec.add_actuator(name=f"{name}_motor", target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT,
                          ctrlrange=[-limit, limit], ctrllimited=True, gear=[1, 0, 0, 0, 0, 0])
    model = spec.compile()

    qpos_index = np.array([model.jnt_qposadr[model.joint(n).id] for n in joint_names])
    qvel_index = np.array([model.jnt_dofadr[model.joint(n).id] for n in joint_names])
    actuator_index = np.array([model.actuator(f"{n}_motor").id for n in joint_names])
    effort = np.array([model.actuator_ctrlrange[a, 1] for a in actuator_index])
    damping = model.dof_damping[qvel_index].copy()
    sole_geoms = {name: model.geom(g).id for name, g in sole_geom_names.items()}
    return MujocoRobot(model, joint_names, qpos_index, qvel_index, actuator_index, effort, damping,
                       sole_geoms, model.body(base.name).id, tuple(model.geom(n).id for n in terrain_names))
