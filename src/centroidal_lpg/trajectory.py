"""Centroidal trajectories: what the LPG produces and the IK consumes."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .contacts import boundary_index
from .dynamics import GRAVITY  # (also re-exported for the IK and the simulator)


@dataclass(frozen=True)
class CentroidalState:
    """Centroidal state and its derivative at one instant (world frame, SI).

    Attributes:
        time: Time from the start of the sequence [s].
        com: CoM position c [m].
        com_velocity: dc/dt [m/s].
        com_acceleration: d2c/dt2 [m/s^2].
        angular_momentum: L_c about the CoM [kg m^2/s].
        angular_momentum_rate: dL_c/dt [N m].
        contact_forces: Per effector in contact, forces at its contact points
            in the world frame [N], shape (P, 3).
    """

    time: float
    com: np.ndarray
    com_velocity: np.ndarray
    com_acceleration: np.ndarray
    angular_momentum: np.ndarray
    angular_momentum_rate: np.ndarray
    contact_forces: dict[str, np.ndarray] = field(default_factory=dict)


@dataclass(frozen=True)
class CentroidalTrajectory:
    """A centroidal trajectory on a time grid (world frame, SI units).

    Attributes:
        times: Knot times from the start of the sequence [s], shape (N,).
        com: CoM positions [m], shape (N, 3).
        com_velocity: [m/s], shape (N, 3).
        com_acceleration: [m/s^2], shape (N, 3).
        angular_momentum: L_c [kg m^2/s], shape (N, 3).
        angular_momentum_rate: dL_c/dt [N m], shape (N, 3).
        contact_forces: Per effector, point forces [N], shape (N, P, 3);
            zero where the effector is not in contact.
        mass: Robot mass [kg].
        plan_id: Plan this trajectory was computed for.
        knot_phases: Phase index of the sequence at each knot, shape (N,),
            as the OCP assigned it to its nodes (``ShootingGrid.phase_of_node``),
            or None for a trajectory that does not come from it (its phases
            are then the sequence's at the knot times).
    """

    times: np.ndarray
    com: np.ndarray
    com_velocity: np.ndarray
    com_acceleration: np.ndarray
    angular_momentum: np.ndarray
    angular_momentum_rate: np.ndarray
    contact_forces: dict[str, np.ndarray]
    mass: float
    plan_id: int = 0
    knot_phases: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.times)

    @property
    def duration(self) -> float:
        """Last knot time minus the first [s]."""
        return float(self.times[-1] - self.times[0])

    def total_force(self) -> np.ndarray:
        """Sum of every contact force at each knot [N], shape (N, 3)."""
        total = np.zeros((len(self.times), 3))
        for forces in self.contact_forces.values():
            total += forces.sum(axis=1)
        return total

    def is_finite(self) -> bool:
        """True when every array holds finite numbers only."""
        arrays = [self.times, self.com, self.com_velocity, self.com_acceleration,
                  self.angular_momentum, self.angular_momentum_rate, *self.contact_forces.values()]
        return all(np.all(np.isfinite(a)) for a in arrays)

    def phase_index_at(self, time: float) -> int | None:
        """Phase index at ``time`` [s] by the knots' phases: the knot's own at
        a knot (the boundary rule of :func:`~centroidal_lpg.contacts.boundary_index`),
        else the one of the knot that starts the interval (an interval lies in
        one phase); None without ``knot_phases``."""
        if self.knot_phases is None:
            return None
        k = min(max(boundary_index(self.times, time), 0), len(self.times) - 1)
        return int(self.knot_phases[k])

    def state_at(self, time: float) -> CentroidalState:
        """State at ``time`` [s], clamped to the grid.

        Between knots whose states integrate into each other by the OCP's
        scheme (the CoM acceleration and the contact torque about a fixed
        point affine in time, :func:`interval_state`), the state is that
        integral, so that a state taken here (the MPC's next initial state, a
        published reference) is one the planned forces produce. Elsewhere
        (hand-made or resampled trajectories) it is a cubic Hermite in
        (c, dc/dt) and linear in the rest. Forces and the CoM acceleration
        are linear either way.
        """
        t = float(np.clip(time, self.times[0], self.times[-1]))
        k = int(np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, len(self.times) - 2))
        h = self.times[k + 1] - self.times[k]
        s = 0.0 if h <= 0 else (t - self.times[k]) / h

        def lerp(a: np.ndarray) -> np.ndarray:
            return (1 - s) * a[k] + s * a[k + 1]

        forces = {name: lerp(f) for name, f in self.contact_forces.items()}
        if h > 0:
            end = interval_state(self, k, h)
            scale = 1.0 + np.abs(np.concatenate([self.com_velocity[k + 1], self.angular_momentum[k + 1] / self.mass]))
            error = np.abs(np.concatenate([end[1] - self.com_velocity[k + 1],
                                           (end[3] - self.angular_momentum[k + 1]) / self.mass])) / scale
            if error.max() <= INTEGRATION_TOLERANCE:
                exact = interval_state(self, k, t - self.times[k])
                return CentroidalState(t, exact[0], exact[1], exact[2], exact[3], exact[4], forces)
        h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
        com = h00 * self.com[k] + h10 * h * self.com_velocity[k] + h01 * self.com[k + 1] \
            + h11 * h * self.com_velocity[k + 1]
        return CentroidalState(t, com, lerp(self.com_velocity), lerp(self.com_acceleration),
                               lerp(self.angular_momentum), lerp(self.angular_momentum_rate), forces)


INTEGRATION_TOLERANCE = 1e-6
"""Largest mismatch [m/s, m^2/s per (1 + |value|)] between a knot and the
integral of the previous one for :meth:`CentroidalTrajectory.state_at` to
use the integral (the OCP's constraint tolerance is 1e-8 to 1e-6)."""

_GAUSS_NODES = np.array([0.5 - np.sqrt(15) / 10, 0.5, 0.5 + np.sqrt(15) / 10])
_GAUSS_WEIGHTS = np.array([5.0, 8.0, 5.0]) / 18.0


def interval_state(trajectory: CentroidalTrajectory, k: int, tau: float
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(c, dc/dt, d2c/dt2, L, dL/dt) at ``tau`` [s] after knot ``k``, integrated by the
    OCP's scheme over the interval [k, k + 1]: c'' affine (so c is a cubic) and
    the contact torque about the world origin W = sum p x f affine, with
    ``d(L + m c x dc)/dt = W + m c x g``; the gravity term (a cubic) is
    integrated exactly by 3-node Gauss-Legendre."""
    h = trajectory.times[k + 1] - trajectory.times[k]
    m = trajectory.mass
    c0, v0 = trajectory.com[k], trajectory.com_velocity[k]
    a0, a1 = trajectory.com_acceleration[k], trajectory.com_acceleration[k + 1]
    jerk = (a1 - a0) / h

    def com(t: float | np.ndarray) -> np.ndarray:
        t = np.asarray(t)[..., None]
        return c0 + v0 * t + a0 * t**2 / 2 + jerk * t**3 / 6

    def contact_torque(j: int) -> np.ndarray:  # W at knot j from its L rate: dL/dt = W + m c x g - m c x c''
        c, a = trajectory.com[j], trajectory.com_acceleration[j]
        return trajectory.angular_momentum_rate[j] - m * np.cross(c, GRAVITY) + m * np.cross(c, a)

    w0, w1 = contact_torque(k), contact_torque(k + 1)
    c = com(tau)
    velocity = v0 + a0 * tau + jerk * tau**2 / 2
    acceleration = a0 + jerk * tau
    nodes = _GAUSS_NODES * tau
    gravity_moment = tau * (_GAUSS_WEIGHTS @ (m * np.cross(com(nodes), GRAVITY)))
    momentum_about_origin = (trajectory.angular_momentum[k] + m * np.cross(c0, v0)
                             + w0 * tau + (w1 - w0) * tau**2 / (2 * h) + gravity_moment)
    angular_momentum = momentum_about_origin - m * np.cross(c, velocity)
    torque = w0 + (w1 - w0) * tau / h
    rate = torque + m * np.cross(c, GRAVITY) - m * np.cross(c, acceleration)
    return c, velocity, acceleration, angular_momentum, rate
