"""MuJoCo simulator of a robot: torques in, measured state out, pushes.

Everything the simulator reports is measured on the physics state: the joint
state, the floating base, the centroidal state (c, dc/dt, L from Pinocchio on
the measured (q, v); d2c/dt2 and dL/dt from the measured contact wrenches and
the push) and the contact wrench of each effector.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np
import pinocchio as pin

from centroidal_lpg.robot import RobotModel
from centroidal_lpg.trajectory import GRAVITY, CentroidalState

from .model import SimSettings, build_mujoco_robot


@dataclass(frozen=True)
class Push:
    """An external wrench on the floating base for a while.

    Attributes:
        force_world: Force at the base's centre of mass, world frame [N], (3,).
        start_time: Simulation time it starts [s].
        duration: How long it lasts [s].
        torque_world: Torque, world frame [N m], (3,).
    """

    force_world: np.ndarray
    start_time: float
    duration: float
    torque_world: np.ndarray = field(default_factory=lambda: np.zeros(3))

    @property
    def impulse(self) -> float:
        """Norm of the linear impulse [N s]."""
        return float(np.linalg.norm(self.force_world) * self.duration)

    def active(self, time: float) -> bool:
        """True while the push acts at ``time`` [s]."""
        return self.start_time <= time < self.start_time + self.duration


@dataclass(frozen=True)
class ContactWrench:
    """Measured wrench the ground applies on an effector.

    Attributes:
        force_world: Total force, world frame [N], (3,).
        torque_world: Torque about the effector frame origin, world axes [N m].
        position_world: Effector frame origin [m], (3,).
    """

    force_world: np.ndarray
    torque_world: np.ndarray
    position_world: np.ndarray


@dataclass(frozen=True)
class MeasuredState:
    """What the simulator measures at one instant.

    Attributes:
        time: Simulation time [s].
        q: Configuration (Pinocchio order, quaternion x, y, z, w), (nq,).
        v: Velocity (Pinocchio convention: base twist in the base frame), (nv,).
        centroidal: Measured centroidal state; ``contact_forces`` hold each
            effector's measured force as a single point force [N], shape (1, 3).
        contact_wrenches: Per effector touching the ground.
    """

    time: float
    q: np.ndarray
    v: np.ndarray
    centroidal: CentroidalState
    contact_wrenches: dict[str, ContactWrench]


class Simulator:
    """A robot in MuJoCo (ground plane + terrain boxes), stepped with joint torques.

    Args:
        robot: The robot (Pinocchio model and config).
        settings: Physics settings (timestep, friction, armature, terrain).
    """

    def __init__(self, robot: RobotModel, settings: SimSettings = SimSettings()) -> None:
        self.robot = robot
        self.settings = settings
        self.mj = build_mujoco_robot(robot, settings)
        self.model = self.mj.model
        self.data = mujoco.MjData(self.model)
        self._pin_data = robot.model.createData()
        self._pushes: list[Push] = []
        self._geom_to_effector = {g: name for name, g in self.mj.sole_geoms.items()}
        self._base_body = self.mj.base_body

    @property
    def time(self) -> float:
        """Simulation time [s]."""
        return float(self.data.time)

    @property
    def timestep(self) -> float:
        """Physics step [s]."""
        return float(self.model.opt.timestep)

    def reset(self, q: np.ndarray, v: np.ndarray | None = None, time: float = 0.0) -> None:
        """Put the robot at (q, v) (Pinocchio convention) at ``time`` [s]."""
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = self.mj.qpos_from_pinocchio(q)
        if v is not None:
            self.data.qvel[:] = self.mj.qvel_from_pinocchio(q, v)
        self.data.time = time
        self._pushes.clear()
        mujoco.mj_forward(self.model, self.data)

    def push(self, push: Push) -> None:
        """Schedule an external push on the floating base."""
        self._pushes.append(push)

    def external_wrench(self, time: float) -> np.ndarray:
        """Sum of the pushes active at ``time``: (force, torque) world, (6,)."""
        wrench = np.zeros(6)
        for push in self._pushes:
            if push.active(time):
                wrench[:3] += push.force_world
                wrench[3:] += push.torque_world
        return wrench

    def step(self, torque: np.ndarray) -> None:
        """Advance one physics step with joint torques (Pinocchio joint order,
        [N m]); torques beyond the URDF limits are clipped by the motors."""
        self.data.ctrl[self.mj.actuator_index] = torque
        self.data.xfrc_applied[self._base_body] = self.external_wrench(self.time)
        mujoco.mj_step(self.model, self.data)

    def contact_wrenches(self) -> dict[str, ContactWrench]:
        """Ground wrench on every effector in contact (world frame)."""
        totals: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        force_contact = np.zeros(6)
        for i in range(self.data.ncon):
            contact = self.data.contact[i]
            if contact.geom1 in self._geom_to_effector:
                name, sign = self._geom_to_effector[contact.geom1], -1.0
            elif contact.geom2 in self._geom_to_effector:
                name, sign = self._geom_to_effector[contact.geom2], 1.0
            else:
                continue
            # mj_contactForce gives the force of geom1 on geom2 in the contact frame.
            mujoco.mj_contactForce(self.model, self.data, i, force_contact)
            frame = contact.frame.reshape(3, 3)
            force_world = sign * frame.T @ force_contact[:3]
            force_sum, moment_sum = totals.get(name, (np.zeros(3), np.zeros(3)))
            totals[name] = (force_sum + force_world, moment_sum + np.cross(contact.pos, force_world))
        wrenches = {}
        for name, (force_world, moment_origin) in totals.items():
            body = self.model.geom_bodyid[self.mj.sole_geoms[name]]
            position = self.data.xpos[body].copy()
            wrenches[name] = ContactWrench(force_world, moment_origin - np.cross(position, force_world), position)
        return wrenches

    def measure(self) -> MeasuredState:
        """The measured state now (after the last step)."""
        q, v = self.mj.pinocchio_from_mujoco(self.data.qpos, self.data.qvel)
        model, data = self.robot.model, self._pin_data
        momentum = pin.computeCentroidalMomentum(model, data, q, v)
        com = data.com[0].copy()
        mass = self.robot.mass
        wrenches = self.contact_wrenches()
        external = self.external_wrench(self.time)
        force = mass * GRAVITY + external[:3]
        torque = external[3:].copy()
        base_com = self.data.xipos[self._base_body]
        torque += np.cross(base_com - com, external[:3])
        for wrench in wrenches.values():
            force += wrench.force_world
            torque += wrench.torque_world + np.cross(wrench.position_world - com, wrench.force_world)
        centroidal = CentroidalState(self.time, com, momentum.linear / mass, force / mass,
                                     momentum.angular.copy(), torque,
                                     {name: w.force_world[None, :] for name, w in wrenches.items()})
        return MeasuredState(self.time, q, v, centroidal, wrenches)

    def effector_positions(self) -> dict[str, np.ndarray]:
        """World position of every effector frame that has a collision shape [m]."""
        positions = {}
        for name, geom in self.mj.sole_geoms.items():
            positions[name] = self.data.xpos[self.model.geom_bodyid[geom]].copy()
        return positions
