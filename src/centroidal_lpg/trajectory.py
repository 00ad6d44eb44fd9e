"""Centroidal trajectories: what the LPG produces and the IK consumes."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .contacts import boundary_index
from .dynamics import GRAVITY  # noqa: F401  (re-exported for the IK and the simulator)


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
        """State at ``time`` [s]: cubic Hermite in (c, dc/dt), linear in the
        rest; clamped to the grid."""
        t = float(np.clip(time, self.times[0], self.times[-1]))
        k = int(np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, len(self.times) - 2))
        h = self.times[k + 1] - self.times[k]
        s = 0.0 if h <= 0 else (t - self.times[k]) / h

        def lerp(a: np.ndarray) -> np.ndarray:
            return (1 - s) * a[k] + s * a[k + 1]

        h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
        com = h00 * self.com[k] + h10 * h * self.com_velocity[k] + h01 * self.com[k + 1] \
            + h11 * h * self.com_velocity[k + 1]
        return CentroidalState(t, com, lerp(self.com_velocity), lerp(self.com_acceleration),
                               lerp(self.angular_momentum), lerp(self.angular_momentum_rate),
                               {name: lerp(f) for name, f in self.contact_forces.items()})
