"""Swing trajectories of effectors between contacts (paper Sec. VI-A).

An effector that breaks a contact at ``t_start`` and makes the next one at
``t_end`` follows a path made of three displacements, each driven by its own
minimum-jerk time law (zero velocity and acceleration at both of its ends):

1. lift along the start contact normal up to the apex height
   ``H = max(z_start, z_end) + clearance`` (z of the highest point of the
   effector's footprint at each contact: the rim of a tilted stone),
2. traverse at height ``H`` to above the landing point,
3. land along the end contact normal.

The laws overlap (the traverse starts half-way through the lift and ends
half-way through the landing), so the path has rounded corners yet the
effector is at height ``H`` during the whole middle of the swing, which is
what clears a stair edge or the rim of a tilted stone: the horizontal motion
happens above every obstacle that is no higher than the two footholds. The
orientation is interpolated by SLERP with the traverse's time law, so it
turns in the air and arrives before the landing ends.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from centroidal_lpg.contacts import ContactPatch, ContactSequence, before_boundary, boundary_index

STEEP_NORMAL_Z = 0.5
"""Below this z component of a contact normal (60 deg from vertical), the
lift offset along the normal is just the clearance (walls, handrail sides)."""


def min_jerk(tau: float) -> tuple[float, float, float]:
    """Minimum-jerk step s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5, clamped to [0, 1].

    Returns:
        (s, ds/dtau, d2s/dtau2); the derivatives vanish at both ends.
    """
    if tau <= 0.0:
        return 0.0, 0.0, 0.0
    if tau >= 1.0:
        return 1.0, 0.0, 0.0
    t2 = tau * tau
    return (t2 * tau * (10.0 + tau * (-15.0 + 6.0 * tau)),
            30.0 * t2 * (1.0 - tau) ** 2,
            60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau))


@dataclass(frozen=True)
class SwingSample:
    """Reference of a swing effector at one instant (world frame).

    Attributes:
        position: Effector frame origin [m], shape (3,).
        velocity: [m/s], shape (3,).
        acceleration: [m/s^2], shape (3,).
        rotation: Effector frame -> world, shape (3, 3).
        angular_velocity: [rad/s], shape (3,).
        angular_acceleration: [rad/s^2], shape (3,).
    """

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    rotation: np.ndarray
    angular_velocity: np.ndarray
    angular_acceleration: np.ndarray


def lift_point(position: np.ndarray, normal: np.ndarray | None, apex_height: float,
               clearance: float) -> np.ndarray:
    """Point above a contact where the lift ends (or the landing starts).

    Args:
        position: Contact position [m], shape (3,).
        normal: Unit contact normal, or None for an effector in the air.
        apex_height: Height the point should reach [m].
        clearance: Offset used on steep surfaces [m].

    Returns:
        ``position + h normal`` at height ``apex_height`` (``h`` = clearance
        on steep surfaces), or ``position`` itself in the air.
    """
    position = np.asarray(position, dtype=float)
    if normal is None:
        return position.copy()
    normal = np.asarray(normal, dtype=float)
    if normal[2] >= STEEP_NORMAL_Z:
        offset = max(apex_height - position[2], 0.0) / normal[2]
    else:
        offset = clearance
    return position + offset * normal


class SwingTrajectory:
    """Lift, traverse, land: one swing of one effector.

    Args:
        t_start: Lift-off time [s].
        t_end: Touch-down time [s].
        transform_start: Effector placement at lift-off, shape (4, 4).
        transform_end: Placement at touch-down, shape (4, 4).
        normal_start: Unit normal of the contact left, or None when the
            effector starts in the air (then it does not lift).
        normal_end: Unit normal of the contact made, or None when it ends in
            the air (then it does not land).
        clearance: Apex above the higher of the two footprints [m].
        lift_fraction: Share of the duration of the lift and of the landing,
            in (0, 0.5] [-].
        footprint: Contact points in the effector frame [m], shape (P, 3)
            (sole corners); the apex is then ``clearance`` above the highest
            of them at both contacts (the rim of a tilted stone) and keeps
            every point that high while the effector turns. Default: the
            frame origin.
    """

    def __init__(self, t_start: float, t_end: float, transform_start: np.ndarray,
                 transform_end: np.ndarray, normal_start: np.ndarray | None,
                 normal_end: np.ndarray | None, clearance: float, lift_fraction: float,
                 footprint: np.ndarray | None = None) -> None:
        if t_end <= t_start:
            raise ValueError(f"swing needs t_end > t_start, got [{t_start}, {t_end}]")
        if not 0.0 < lift_fraction <= 0.5:
            raise ValueError(f"lift_fraction must be in (0, 0.5], got {lift_fraction}")
        self.t_start = float(t_start)
        self.t_end = float(t_end)
        self.position_start = np.asarray(transform_start, dtype=float)[:3, 3].copy()
        self.position_end = np.asarray(transform_end, dtype=float)[:3, 3].copy()
        self.rotation_start = np.asarray(transform_start, dtype=float)[:3, :3].copy()
        self.rotation_end = np.asarray(transform_end, dtype=float)[:3, :3].copy()
        points = np.zeros((1, 3)) if footprint is None else np.asarray(footprint, dtype=float)
        ends = [(self.position_start, self.rotation_start, normal_start),
                (self.position_end, self.rotation_end, normal_end)]
        tops = [float(np.max(p[2] + points @ r[2])) for p, r, n in ends if n is not None]
        if not tops:
            tops = [float(np.max(p[2] + points @ r[2])) for p, r, _ in ends]
        # Lowest point of the footprint below the frame origin over the SLERP.
        axis = pin.log3(self.rotation_start.T @ self.rotation_end)
        drop = max(float(np.max(-(points @ (self.rotation_start @ pin.exp3(s * axis))[2])))
                   for s in np.linspace(0.0, 1.0, 11))
        self.apex_height = max(tops) + clearance + max(drop, 0.0)
        self.lift_end = lift_point(self.position_start, normal_start, self.apex_height, clearance)
        self.land_start = lift_point(self.position_end, normal_end, self.apex_height, clearance)
        self._displacements = (self.lift_end - self.position_start, self.land_start - self.lift_end,
                               self.position_end - self.land_start)
        f = float(lift_fraction)
        # Normalised time windows of the lift, traverse and landing laws.
        self._windows = ((0.0, f), (0.5 * f, 1.0 - 0.5 * f), (1.0 - f, 1.0))
        # Constant world axis of the SLERP: R(s) = exp(s [axis]x) R_start.
        self._rotation_axis_world = self.rotation_start @ pin.log3(self.rotation_start.T @ self.rotation_end)

    @property
    def duration(self) -> float:
        """Swing duration [s]."""
        return self.t_end - self.t_start

    def _law(self, window: int, tau: float) -> tuple[float, float, float]:
        lo, hi = self._windows[window]
        span = (hi - lo) * self.duration
        s, ds, dds = min_jerk((tau - lo) / (hi - lo))
        return s, ds / span, dds / (span * span)

    def sample(self, time: float) -> SwingSample:
        """Position, rotation and their derivatives at ``time`` [s] (clamped)."""
        tau = (time - self.t_start) / self.duration
        position = self.position_start.copy()
        velocity = np.zeros(3)
        acceleration = np.zeros(3)
        for window, displacement in enumerate(self._displacements):
            s, ds, dds = self._law(window, tau)
            position += s * displacement
            velocity += ds * displacement
            acceleration += dds * displacement
        s, ds, dds = self._law(1, tau)
        rotation = pin.exp3(s * self._rotation_axis_world) @ self.rotation_start
        return SwingSample(position, velocity, acceleration, rotation,
                           ds * self._rotation_axis_world, dds * self._rotation_axis_world)


@dataclass(frozen=True)
class ContactInterval:
    """An effector held on one patch over [t_start, t_end).

    Attributes:
        effector: Effector name.
        t_start: Touch-down time [s].
        t_end: Lift-off time [s] (the sequence end when it never lifts).
        patch: The contact.
    """

    effector: str
    t_start: float
    t_end: float
    patch: ContactPatch


@dataclass(frozen=True)
class SwingInterval:
    """An effector moving over [t_start, t_end).

    Attributes:
        effector: Effector name.
        t_start: Start of the motion [s].
        t_end: End of the motion [s].
        start: Contact left, or None when the effector starts in the air
            (its start placement is then read from the robot at ``t_start``).
        end: Contact made, or None when it ends in the air (it then rises
            by the clearance along the start normal and is released).
    """

    effector: str
    t_start: float
    t_end: float
    start: ContactPatch | None
    end: ContactPatch | None


class ContactSchedule:
    """What each effector does at each time: in contact, swinging or free.

    Built from a contact sequence. An effector in contact in consecutive
    phases on the same patch has one contact interval; between two contacts
    it swings over the phases without it. An effector that enters contact
    from the air approaches during the phase just before the contact; one
    that leaves for good rises during the phase just after. Otherwise it is
    free (not tracked).

    Args:
        sequence: The contact sequence.
    """

    def __init__(self, sequence: ContactSequence) -> None:
        self.sequence = sequence
        starts, ends = sequence.start_times, sequence.end_times  # the sequence's own boundaries
        self.intervals: dict[str, list[ContactInterval | SwingInterval]] = {}
        for effector in sequence.effectors:
            runs: list[tuple[int, int, ContactPatch]] = []  # first phase, last phase, patch
            for index, phase in enumerate(sequence.phases):
                patch = phase.contact(effector)
                if patch is None:
                    continue
                if runs and runs[-1][1] == index - 1 and _same_placement(runs[-1][2], patch):
                    runs[-1] = (runs[-1][0], index, runs[-1][2])
                else:
                    runs.append((index, index, patch))
            items: list[ContactInterval | SwingInterval] = []
            first = runs[0][0]
            if first > 0:
                items.append(SwingInterval(effector, float(starts[first - 1]), float(starts[first]),
                                           None, runs[0][2]))
            for k, (begin, end, patch) in enumerate(runs):
                items.append(ContactInterval(effector, float(starts[begin]), float(ends[end]), patch))
                if k + 1 < len(runs):
                    following = runs[k + 1]
                    if following[0] > end + 1:
                        items.append(SwingInterval(effector, float(ends[end]), float(starts[following[0]]),
                                                   patch, following[2]))
                elif end + 1 < len(sequence.phases):
                    items.append(SwingInterval(effector, float(ends[end]), float(ends[end + 1]), patch, None))
            self.intervals[effector] = items
        self._starts = {name: [item.t_start for item in items] for name, items in self.intervals.items()}

    def active(self, effector: str, time: float) -> ContactInterval | SwingInterval | None:
        """Interval of ``effector`` containing ``time`` [s], or None when free.

        The boundary rule is the sequence's (``centroidal_lpg.contacts.boundary_index``):
        a time at a touch-down (within the tolerance) is in the contact, one
        at a lift-off is in the swing. A contact interval of the last phase
        stays active after the end.
        """
        items = self.intervals.get(effector)
        if not items:
            return None
        index = boundary_index(self._starts[effector], time)
        if index < 0:
            return None
        item = items[index]
        holds_to_the_end = (isinstance(item, ContactInterval) and index == len(items) - 1
                            and item.t_end == self.sequence.duration)
        return item if before_boundary(time, item.t_end) or holds_to_the_end else None

    def contact_intervals(self) -> list[ContactInterval]:
        """Every contact interval, of every effector."""
        return [item for items in self.intervals.values() for item in items
                if isinstance(item, ContactInterval)]


def _same_placement(a: ContactPatch, b: ContactPatch) -> bool:
    return bool(np.allclose(a.position_world, b.position_world, atol=1e-9)
                and np.allclose(a.rotation_world, b.rotation_world, atol=1e-9))


def swing_trajectory(interval: SwingInterval, transform_start: np.ndarray, clearance: float,
                     lift_fraction: float, footprint: np.ndarray | None = None) -> SwingTrajectory:
    """Trajectory of a swing interval.

    Args:
        interval: The swing.
        transform_start: Effector placement at ``interval.t_start`` (used
            when the swing starts in the air; the planned patch otherwise),
            shape (4, 4).
        clearance: Apex above the higher foothold [m].
        lift_fraction: See :class:`SwingTrajectory`.
        footprint: See :class:`SwingTrajectory`.
    """
    normal_start = None
    if interval.start is not None:
        transform_start = interval.start.transform_contact_to_world
        normal_start = interval.start.normal_world
    if interval.end is not None:
        transform_end = interval.end.transform_contact_to_world
        normal_end = interval.end.normal_world
    else:
        # Released for good: rise by the clearance along the start normal.
        transform_end = np.array(transform_start, dtype=float, copy=True)
        start = transform_end[:3, 3]
        transform_end[:3, 3] = lift_point(start, normal_start, start[2] + clearance, clearance)
        normal_end = None
    return SwingTrajectory(interval.t_start, interval.t_end, transform_start, transform_end,
                           normal_start, normal_end, clearance, lift_fraction, footprint)
