"""Dynamic consistency of a centroidal solution: contact forces that exist,
lie in their friction cones and reproduce the centroidal dynamics."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..contacts import ContactSequence
from ..dynamics import G0
from ..ocp import CentroidalOcp
from ..ocp.grid import ShootingGrid
from ..trajectory import CentroidalTrajectory


@dataclass(frozen=True)
class Consistency:
    """Worst violations over the nodes of a trajectory.

    Attributes:
        consistent: Every node has finite forces inside their cones (zero
            forces where the distribution is NaN) that reproduce the planned
            rates within the tolerances.
        missing_nodes: Nodes without a force distribution (NaN forces) whose
            wrench zero forces do not reproduce within the tolerances either.
        cone_violation: Largest ``||f_t|| - mu f_n`` over the points, per unit weight [-].
        force_residual: Largest ``|sum f - m (ddc + g)|`` per unit weight [-].
        torque_residual: Largest ``|sum (p - c) x f - dL/dt|`` per unit weight [m].
    """

    consistent: bool
    missing_nodes: int
    cone_violation: float
    force_residual: float
    torque_residual: float


def check_consistency(ocp: CentroidalOcp, sequence: ContactSequence, grid: ShootingGrid,
                      trajectory: CentroidalTrajectory, cone_tolerance: float = 1e-5,
                      residual_tolerance: float = 1e-3) -> Consistency:
    """Check the point forces of a solution at every shooting node.

    Args:
        ocp: The OCP that produced the solution (contact points of each node).
        sequence: Its contact sequence.
        grid: The solution's shooting grid.
        trajectory: The solution's trajectory (forces in world frame [N]).
        cone_tolerance: Allowed cone violation per unit weight [-].
        residual_tolerance: Allowed dynamics residual per unit weight [-, m].
    """
    weight = trajectory.mass * G0
    gravity = np.array([0.0, 0.0, -G0])
    missing, cone, force_residual, torque_residual = 0, 0.0, 0.0, 0.0
    for k in range(len(grid.times)):
        points = ocp.node_contact_points(sequence, grid, k)
        phase_index = grid.phase_of_interval[min(k, grid.intervals - 1)]
        total_force, total_torque = np.zeros(3), np.zeros(3)
        finite = True
        for name, points_world in points.items():
            forces = trajectory.contact_forces[name][k]
            if not np.all(np.isfinite(forces)):
                # No exact distribution: zero forces (always in the cones) stand in, and the
                # residuals below decide. They explain a wrench at the cones' apex (a ballistic
                # instant, 1e-4 mg) whose squared cone row the solver left at -1e-8.
                finite = False
                continue
            patch = sequence.phases[phase_index].contact(name) or sequence.phases[grid.phase_of_interval[k - 1]].contact(name)
            normal = patch.normal_world
            normal_part = forces @ normal
            tangential = np.linalg.norm(forces - np.outer(normal_part, normal), axis=1)
            cone = max(cone, float(np.max(tangential - patch.friction_coefficient * normal_part)) / weight)
            total_force += forces.sum(axis=0)
            total_torque += np.cross(points_world - trajectory.com[k], forces).sum(axis=0)
        expected_force = trajectory.mass * (trajectory.com_acceleration[k] - gravity)
        node_force = float(np.linalg.norm(total_force - expected_force)) / weight
        node_torque = float(np.linalg.norm(total_torque - trajectory.angular_momentum_rate[k])) / weight
        if not finite and max(node_force, node_torque) > residual_tolerance:
            missing += 1
            continue
        force_residual = max(force_residual, node_force)
        torque_residual = max(torque_residual, node_torque)
    consistent = (missing == 0 and cone <= cone_tolerance and force_residual <= residual_tolerance
                  and torque_residual <= residual_tolerance)
    return Consistency(consistent, missing, cone, force_residual, torque_residual)
