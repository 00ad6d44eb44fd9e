"""Whole-body tracking controller: IK references + planned contact forces ->
joint torques, by a weighted inverse-dynamics QP (Pinocchio + ProxSuite).

Decision variables: generalised acceleration dv (nv) and one 3D force per
contact point of the effectors in contact. Constraints: the floating-base rows
of the equations of motion, zero acceleration of every contact frame (with a
velocity damping term), a linearised friction cone and a minimal normal force
at every contact point, the URDF torque and joint position limits. Costs: posture (PD
around the reference acceleration; light on the limbs that a contact or a
swing target already places), swing effectors (PD around their targets),
the centroidal momentum rate that drives the *measured* CoM and angular
momentum back to the reference (closed loop; weight 0 in the joint-space
preset) and the planned forces (a small weight: the planned
distribution is one of many, the QP re-distributes for the measured state).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import pinocchio as pin
import proxsuite

from centroidal_lpg.robot import RobotModel
from centroidal_lpg.trajectory import GRAVITY, CentroidalState

from ..swing import SwingSample


@dataclass(frozen=True)
class WholeBodyReference:
    """What the controller tracks at one instant.

    Attributes:
        time: Sequence time [s].
        q: Reference configuration (Pinocchio, free flyer), shape (nq,).
        v: Reference velocity, shape (nv,).
        a: Reference acceleration, shape (nv,).
        contacts: Effectors in contact (planned).
        contact_forces: Planned point forces per effector in contact, world
            frame [N], shape (P, 3).
        centroidal: Planned centroidal state (c, dc, ddc, L, dL) at ``time``.
        effector_targets: Targets of effectors out of contact (swing feet).
    """

    time: float
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    contacts: tuple[str, ...]
    contact_forces: dict[str, np.ndarray]
    centroidal: CentroidalState
    effector_targets: dict[str, SwingSample] = field(default_factory=dict)


@dataclass(frozen=True)
class ControllerSettings:
    """Gains and weights of the tracking QP.

    Two presets: :meth:`joint_space` tracks the IK's joint trajectory and the
    planned forces with no feedback on the centroidal state (open loop);
    :meth:`task_space` (the default) tracks the measured CoM, angular
    momentum and swing feet, with the posture in the null space.

    Attributes:
        joint_stiffness: Posture PD stiffness [1/s^2].
        joint_damping: Posture PD damping [1/s].
        posture_weight: Weight of the joint-acceleration task [-].
        limb_posture_weight: The same on the joints of a limb whose
            effector is in contact or swinging (legs while walking) [-]: far
            lower, so that the posture does not drag the CoM.
        base_orientation_weight: Weight of the base-orientation part of the
            posture task [-] (its translation is left to the other tasks).
        momentum_weight: Weight of the centroidal task [-]; 0 = no feedback
            on the measured centroidal state.
        effector_weight: Weight of the swing-effector tasks [-].
        effector_stiffness: Swing-effector PD stiffness [1/s^2].
        effector_damping: Swing-effector PD damping [1/s].
        com_stiffness: CoM feedback stiffness [1/s^2].
        com_damping: CoM feedback damping [1/s].
        angular_momentum_gain: Angular momentum feedback gain [1/s].
        angular_momentum_weight: Weight of the angular part of the centroidal
            task relative to the linear part [-].
        force_weight: Weight of ||f - f_planned||^2 [1/N^2 scaled].
        contact_damping: Contact-frame velocity damping in the acceleration
            constraint [1/s].
        joint_limit_horizon: The QP keeps every joint within its URDF limits
            over this look-ahead at constant acceleration [s].
        friction_coefficient: Friction used in the controller's cone [-]
            (below the simulator's so that the planned forces do not slip).
        min_normal_force: Smallest normal force per contact point [N].
    """

    joint_stiffness: float = 400.0
    joint_damping: float = 40.0
    posture_weight: float = 1e-3
    limb_posture_weight: float = 1e-4
    base_orientation_weight: float = 1e-2
    momentum_weight: float = 1.0
    effector_weight: float = 1.0
    effector_stiffness: float = 900.0
    effector_damping: float = 60.0
    com_stiffness: float = 60.0
    com_damping: float = 16.0
    angular_momentum_gain: float = 10.0
    angular_momentum_weight: float = 0.1
    force_weight: float = 1e-6
    contact_damping: float = 20.0
    joint_limit_horizon: float = 0.1
    friction_coefficient: float = 0.5
    min_normal_force: float = 1.0

    @classmethod
    def task_space(cls, **changes) -> "ControllerSettings":
        """Closed loop on the measured centroidal state (the default)."""
        return replace(cls(), **changes)

    @classmethod
    def joint_space(cls, **changes) -> "ControllerSettings":
        """Open loop: joint trajectory + planned forces, no centroidal feedback."""
        return replace(cls(posture_weight=1.0, limb_posture_weight=1.0, base_orientation_weight=0.0,
                           momentum_weight=0.0, effector_weight=0.0), **changes)


@dataclass(frozen=True)
class ControlOutput:
    """Result of one controller call.

    Attributes:
        torque: Joint torques in Pinocchio joint order [N m], shape (nj,),
            already clipped to the effort limits.
        acceleration: QP generalised acceleration, shape (nv,).
        contact_forces: QP point forces per effector in contact, world [N].
        qp_status: ProxSuite status name.
        qp_iterations: ProxSuite iterations.
        saturated: True when a torque hit its limit.
    """

    torque: np.ndarray
    acceleration: np.ndarray
    contact_forces: dict[str, np.ndarray]
    qp_status: str
    qp_iterations: int
    saturated: bool = False


class TrackingController:
    """Inverse-dynamics QP tracking a whole-body reference.

    Args:
        robot: Robot whose Pinocchio model is copied (with the simulated
            joints' armature added to the copy).
        effort_limit: Torque limits in Pinocchio joint order [N m], shape (nj,).
        joint_damping: Viscous joint damping the plant applies [N m s/rad],
            compensated in the torques.
        armature: Rotor inertia of every joint [kg m^2], as in the plant.
        settings: Gains and weights.

    Raises:
        ValueError: The robot has a joint with more than one DoF.
    """

    def __init__(self, robot: RobotModel, effort_limit: np.ndarray, joint_damping: np.ndarray,
                 armature: float, settings: ControllerSettings = ControllerSettings()) -> None:
        self.robot = robot
        self.model = pin.Model(robot.model)
        self.model.armature[6:] = armature
        self.data = self.model.createData()
        self.effort_limit = np.asarray(effort_limit, dtype=float)
        self.joint_damping = np.asarray(joint_damping, dtype=float)
        self.settings = settings
        self._solvers: dict[tuple[str, ...], proxsuite.proxqp.dense.QP] = {}
        self._limb_dofs = {name: _chain_dofs(self.model, frame) for name, frame in robot.frame_ids.items()}
        if self.model.nq - 7 != self.model.nv - 6:
            raise ValueError(f"{robot.config.name}: the controller needs one-DoF joints (nq - 7 == nv - 6)")
        # Joint position limits in joint order [rad], shape (2, nj).
        self.position_limits = np.stack([self.model.lowerPositionLimit[7:], self.model.upperPositionLimit[7:]])

    def _solve(self, contacts: tuple[str, ...], *problem: np.ndarray) -> proxsuite.proxqp.dense.QP:
        # One solver per contact set: its dimensions depend on the contacts.
        solver = self._solvers.get(contacts)
        if solver is None:
            hessian, _, a_eq, _, c_in, _, _ = problem
            solver = proxsuite.proxqp.dense.QP(hessian.shape[0], a_eq.shape[0], c_in.shape[0])
            solver.settings.eps_abs = 1e-6
            solver.settings.max_iter = 200
            solver.settings.verbose = False
            solver.init(*problem)
            self._solvers[contacts] = solver
        else:
            solver.update(*problem)
        solver.solve()
        return solver

    def compute(self, q: np.ndarray, v: np.ndarray, reference: WholeBodyReference) -> ControlOutput:
        """Torques for the measured state (q, v) to track ``reference``.

        Args:
            q: Measured configuration, shape (nq,).
            v: Measured velocity, shape (nv,).
            reference: Reference at the current time.
        """
        s = self.settings
        model, data = self.model, self.data
        nv = model.nv
        pin.computeAllTerms(model, data, q, v)
        mass_matrix = np.triu(data.M) + np.triu(data.M, 1).T
        nonlinear = data.nle.copy()
        # Drift accelerations (dv = 0) of frames and momentum.
        pin.forwardKinematics(model, data, q, v, np.zeros(nv))
        pin.updateFramePlacements(model, data)
        dh_drift = pin.computeCentroidalMomentumTimeVariation(model, data, q, v, np.zeros(nv))
        dh_drift = np.concatenate([dh_drift.linear, dh_drift.angular])
        momentum_matrix = pin.computeCentroidalMap(model, data, q).copy()
        hg = momentum_matrix @ v
        com = data.com[0].copy()

        contacts = tuple(c for c in reference.contacts if c in self.robot.frame_ids)
        points_per_contact = [len(self.robot.config.effectors[c].points_in_contact_frame) for c in contacts]
        n_f = 3 * sum(points_per_contact)
        n_var = nv + n_f
        jacobian_points = np.zeros((n_f, nv))
        constraint_rows, constraint_rhs = [], []
        cone_rows = []
        row = 0
        for contact, n_points in zip(contacts, points_per_contact):
            frame_id = self.robot.frame_ids[contact]
            jacobian_local = pin.getFrameJacobian(model, data, frame_id, pin.LOCAL)
            drift_local = pin.getFrameAcceleration(model, data, frame_id, pin.LOCAL).vector
            velocity_local = jacobian_local @ v
            if n_points > 1:
                constraint_rows.append(jacobian_local)
                constraint_rhs.append(-drift_local - s.contact_damping * velocity_local)
            else:
                # A point may roll: hold its classical (not spatial) acceleration at zero.
                drift_point = pin.getFrameClassicalAcceleration(model, data, frame_id, pin.LOCAL).linear
                constraint_rows.append(jacobian_local[:3])
                constraint_rhs.append(-drift_point - s.contact_damping * velocity_local[:3])
            placement = data.oMf[frame_id]
            rotation_contact_to_world = placement.rotation
            jacobian_world = pin.getFrameJacobian(model, data, frame_id, pin.LOCAL_WORLD_ALIGNED)
            for point in self.robot.config.effectors[contact].points_in_contact_frame:
                offset_world = rotation_contact_to_world @ point
                jacobian_points[row:row + 3] = jacobian_world[:3] - pin.skew(offset_world) @ jacobian_world[3:]
                cone_rows.append((row, rotation_contact_to_world))
                row += 3

        # Equalities: floating-base dynamics, contact accelerations.
        n_contact_rows = sum(r.shape[0] for r in constraint_rows)
        a_eq = np.zeros((6 + n_contact_rows, n_var))
        b_eq = np.zeros(6 + n_contact_rows)
        a_eq[:6, :nv] = mass_matrix[:6]
        a_eq[:6, nv:] = -jacobian_points[:, :6].T
        b_eq[:6] = -nonlinear[:6]
        offset = 6
        for rows, rhs in zip(constraint_rows, constraint_rhs):
            a_eq[offset:offset + rows.shape[0], :nv] = rows
            b_eq[offset:offset + rows.shape[0]] = rhs
            offset += rows.shape[0]

        # Inequalities: torque limits, friction pyramid + min normal force,
        # joint position limits.
        nj = nv - 6
        n_cone = 5 * len(cone_rows)
        c_in = np.zeros((2 * nj + n_cone, n_var))
        lower = np.zeros(2 * nj + n_cone)
        upper = np.zeros(2 * nj + n_cone)
        damping_torque = self.joint_damping * v[6:]
        c_in[:nj, :nv] = mass_matrix[6:]
        c_in[:nj, nv:] = -jacobian_points[:, 6:].T
        lower[:nj] = -self.effort_limit - nonlinear[6:] - damping_torque
        upper[:nj] = self.effort_limit - nonlinear[6:] - damping_torque
        mu = s.friction_coefficient / np.sqrt(2.0)  # inner pyramid of the cone
        for k, (force_row, rotation) in enumerate(cone_rows):
            tx, ty, normal = rotation[:, 0], rotation[:, 1], rotation[:, 2]
            block = np.stack([tx - mu * normal, -tx - mu * normal, ty - mu * normal, -ty - mu * normal, normal])
            r0 = nj + 5 * k
            c_in[r0:r0 + 5, nv + force_row:nv + force_row + 3] = block
            lower[r0:r0 + 4] = -1e20
            upper[r0:r0 + 4] = 0.0
            lower[r0 + 4] = s.min_normal_force
            upper[r0 + 4] = 1e20
        # The plant stops a joint at its URDF limit: an acceleration that would
        # cross it within the horizon is one the QP would plan on and not get.
        # The band always contains the braking acceleration, so it never
        # conflicts with itself, even past a limit.
        r0 = nj + n_cone
        horizon = s.joint_limit_horizon
        c_in[r0:, 6:nv] = np.eye(nj)
        drift = q[7:] + horizon * v[6:]
        lower[r0:] = 2.0 * (self.position_limits[0] - drift) / horizon**2
        upper[r0:] = 2.0 * (self.position_limits[1] - drift) / horizon**2

        # Cost.
        hessian = np.zeros((n_var, n_var))
        gradient = np.zeros(n_var)
        error = pin.difference(model, q, reference.q)
        dv_desired = reference.a + s.joint_stiffness * error + s.joint_damping * (reference.v - v)
        weights = np.full(nv, s.posture_weight)
        # A limb that holds a contact or follows a swing target is already
        # placed by its task and by the base: its posture term only pulls the
        # base, hence the CoM, back towards the reference posture's (a bias the
        # CoM feedback must fight, and that re-planning from the measured
        # state never corrects). It keeps a light hold away from singularities.
        for effector in set(contacts) | set(reference.effector_targets):
            if effector in self._limb_dofs:
                weights[self._limb_dofs[effector]] = s.limb_posture_weight
        weights[:3] = 0.0
        weights[3:6] = s.base_orientation_weight
        hessian[:nv, :nv] += np.diag(weights)
        gradient[:nv] -= weights * dv_desired
        if s.effector_weight > 0:
            for effector, target in reference.effector_targets.items():
                if effector in contacts or effector not in self.robot.frame_ids:
                    continue
                frame_id = self.robot.frame_ids[effector]
                jacobian = pin.getFrameJacobian(model, data, frame_id, pin.LOCAL_WORLD_ALIGNED)
                drift = pin.getFrameClassicalAcceleration(model, data, frame_id, pin.LOCAL_WORLD_ALIGNED).vector
                twist = jacobian @ v
                placement = data.oMf[frame_id]
                desired = np.empty(6)
                desired[:3] = (target.acceleration + s.effector_stiffness * (target.position - placement.translation)
                               + s.effector_damping * (target.velocity - twist[:3]))
                rotation_error = pin.log3(target.rotation @ placement.rotation.T)
                desired[3:] = (target.angular_acceleration + s.effector_stiffness * rotation_error
                               + s.effector_damping * (target.angular_velocity - twist[3:]))
                # A point contact (a hand on a rail) has no orientation to make:
                # only its position is a task, the arm keeps its wrist free.
                rows = 3 if self.robot.config.effectors[effector].kind == "point" else 6
                hessian[:nv, :nv] += s.effector_weight * jacobian[:rows].T @ jacobian[:rows]
                gradient[:nv] -= s.effector_weight * jacobian[:rows].T @ (desired - drift)[:rows]
        if s.momentum_weight > 0:
            ref = reference.centroidal
            mass = self.robot.mass
            dl_desired = mass * (ref.com_acceleration + s.com_stiffness * (ref.com - com)
                                 + s.com_damping * (ref.com_velocity - hg[:3] / mass))
            dk_desired = ref.angular_momentum_rate + s.angular_momentum_gain * (ref.angular_momentum - hg[3:])
            target = np.concatenate([dl_desired, dk_desired]) - dh_drift
            # Scale by the mass so both tasks are in [m/s^2]-like units.
            # Per unit mass, so that the task is in [m/s^2]; the angular part
            # weighs less: it is what the robot gives up to keep its balance.
            w = s.momentum_weight / mass**2 * np.r_[np.ones(3), np.full(3, s.angular_momentum_weight)]
            hessian[:nv, :nv] += momentum_matrix.T @ (w[:, None] * momentum_matrix)
            gradient[:nv] -= momentum_matrix.T @ (w * target)
        planned = np.concatenate([np.asarray(reference.contact_forces.get(c, np.zeros((n, 3)))).reshape(-1)
                                  for c, n in zip(contacts, points_per_contact)]) if n_f else np.zeros(0)
        hessian[nv:, nv:] += s.force_weight * np.eye(n_f)
        gradient[nv:] -= s.force_weight * planned
        hessian[np.diag_indices(n_var)] += 1e-8  # strictly convex for the solver

        solver = self._solve(contacts, hessian, gradient, a_eq, b_eq, c_in, lower, upper)
        x = solver.results.x
        acceleration = x[:nv]
        forces = x[nv:]
        torque = mass_matrix[6:] @ acceleration + nonlinear[6:] - jacobian_points[:, 6:].T @ forces + damping_torque
        clipped = np.clip(torque, -self.effort_limit, self.effort_limit)
        forces_by_contact = {}
        offset = 0
        for contact, n_points in zip(contacts, points_per_contact):
            forces_by_contact[contact] = forces[offset:offset + 3 * n_points].reshape(n_points, 3)
            offset += 3 * n_points
        return ControlOutput(clipped, acceleration, forces_by_contact, str(solver.results.info.status),
                             int(solver.results.info.iter),
                             bool(np.any(np.abs(torque) > self.effort_limit * (1 + 1e-6))))


def _chain_dofs(model: pin.Model, frame_id: int) -> np.ndarray:
    """Velocity indices of the actuated joints between the floating base and
    a frame (the limb that carries it)."""
    dofs = []
    joint = model.frames[frame_id].parentJoint
    while joint > 1:  # joint 1 is the free flyer
        dofs.extend(range(model.idx_vs[joint], model.idx_vs[joint] + model.nvs[joint]))
        joint = model.parents[joint]
    return np.array(sorted(dofs), dtype=int)


def standing_forces(robot: RobotModel, q: np.ndarray, contacts: tuple[str, ...]) -> dict[str, np.ndarray]:
    """Vertical point forces that carry the weight with the centre of pressure
    under the CoM of ``q`` (static equilibrium), world frame [N].

    The least-norm split of the weight over the contact points whose
    weighted mean position is the CoM's ground projection.
    """
    points = []
    for contact in contacts:
        placement = robot.transform_effector_to_world(q, contact)
        local = robot.config.effectors[contact].points_in_contact_frame
        points.append(local @ placement[:3, :3].T + placement[:3, 3])
    points_world = np.concatenate(points)
    com = robot.com(q)
    # sum w = 1, sum w p_xy = c_xy, least ||w||.
    constraints = np.vstack([np.ones(len(points_world)), points_world[:, 0], points_world[:, 1]])
    weights = np.linalg.lstsq(constraints, np.array([1.0, com[0], com[1]]), rcond=None)[0]
    weight = -robot.mass * GRAVITY
    forces, offset = {}, 0
    for contact, p in zip(contacts, points):
        forces[contact] = np.outer(weights[offset:offset + len(p)], weight)
        offset += len(p)
    return forces
