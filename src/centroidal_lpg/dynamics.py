"""Exact Newton-Euler centroidal dynamics (paper eq. 4 and 5), scaled.

Scaling (what the OCP works with):
    * positions in [m], time in [s];
    * forces in units of the robot's weight m*g0 (``f_hat = f / (m g0)``);
    * torques in [m] (``tau_hat = tau / (m g0)``);
    * angular momentum per unit mass ``l = L_c / m`` [m^2/s].

With these units the dynamics of the state ``x = (c, dc, l)`` read

    ddc = g0 * sum_j f_hat_j + g                                  (4a)
    dl  = g0 * sum_j (p_j - c) x f_hat_j                          (4b)

for point forces, and for the 6D wrench ``(f_hat, tau_hat_r)`` taken about a
reference point r (the CWC is built about it, see :mod:`centroidal_lpg.cwc`)

    ddc = g0 * f_hat + g                                          (5a)
    dl  = g0 * (tau_hat_r + (r - c) x f_hat)                      (5b)

which are eq. (5) with the torque moved from the world origin to r.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

G0 = 9.81
"""Gravity magnitude [m/s^2]."""
GRAVITY = np.array([0.0, 0.0, -G0])
"""Gravity vector in the world frame [m/s^2]."""
STATE_SIZE = 9
"""Size of the centroidal state (c, dc, l)."""


def com_acceleration_from_forces(forces_hat: ca.SX | np.ndarray) -> ca.SX | np.ndarray:
    """CoM acceleration [m/s^2] from point forces in weight units, shape (3, P)."""
    total = ca.sum2(forces_hat) if isinstance(forces_hat, (ca.SX, ca.MX)) else forces_hat.sum(axis=1)
    return G0 * total + GRAVITY


def angular_momentum_rate_from_forces(com: ca.SX | np.ndarray, points: ca.SX | np.ndarray,
                                      forces_hat: ca.SX | np.ndarray) -> ca.SX | np.ndarray:
    """Rate of the angular momentum per unit mass dl/dt [m^2/s^2] (eq. 4b).

    Args:
        com: CoM position [m], shape (3,).
        points: Contact points [m], shape (3, P).
        forces_hat: Point forces in weight units, shape (3, P).
    """
    if isinstance(forces_hat, (ca.SX, ca.MX)):
        total = 0
        for j in range(forces_hat.shape[1]):
            total = total + ca.cross(points[:, j] - com, forces_hat[:, j])
        return G0 * total
    return G0 * np.cross((points - com[:, None]).T, forces_hat.T).sum(axis=0)


def com_acceleration_from_wrench(wrench_hat):
    """CoM acceleration [m/s^2] from the scaled wrench (f_hat, tau_hat_r)."""
    return G0 * wrench_hat[0:3] + GRAVITY


def angular_momentum_rate_from_wrench(com, reference_point, wrench_hat):
    """dl/dt [m^2/s^2] from the scaled wrench about ``reference_point`` (eq. 5b)."""
    f_hat, tau_hat = wrench_hat[0:3], wrench_hat[3:6]
    if isinstance(wrench_hat, (ca.SX, ca.MX)):
        return G0 * (tau_hat + ca.cross(reference_point - com, f_hat))
    return G0 * (tau_hat + np.cross(reference_point - com, f_hat))


def wrench_from_forces(points: np.ndarray, forces: np.ndarray, reference_point: np.ndarray) -> np.ndarray:
    """Wrench (f, tau_r) of point forces about ``reference_point``, shape (6,).

    Args:
        points: Contact points [m], shape (P, 3).
        forces: Forces [any unit], shape (P, 3).
        reference_point: Point the torque is taken about [m], shape (3,).
    """
    return np.concatenate([forces.sum(axis=0), np.cross(points - reference_point, forces).sum(axis=0)])
