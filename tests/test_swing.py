"""Swing trajectories and contact schedules (wb_ik.swing)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from centroidal_lpg.contacts import ContactPatch, ContactPhase, ContactSequence, rotation_from_rpy
from centroidal_lpg.scenario import load_scenario
from wb_ik.swing import (ContactInterval, ContactSchedule, SwingInterval, SwingTrajectory, min_jerk,
                         swing_trajectory)

CLEARANCE = 0.05
LIFT_FRACTION = 0.4
SOLE_CORNERS = np.array([[0.1, 0.065, 0.0], [0.1, -0.065, 0.0], [-0.1, -0.065, 0.0], [-0.1, 0.065, 0.0]])


def transform(position, rotation=np.eye(3)) -> np.ndarray:
    result = np.eye(4)
    result[:3, :3] = rotation
    result[:3, 3] = position
    return result


def random_swing(rng: np.random.Generator) -> SwingTrajectory:
    start = transform(rng.uniform(-0.3, 0.3, 3), rotation_from_rpy(*rng.uniform(-0.3, 0.3, 3)))
    end = transform(rng.uniform(-0.3, 0.3, 3), rotation_from_rpy(*rng.uniform(-0.3, 0.3, 3)))
    t0 = rng.uniform(0, 2)
    return SwingTrajectory(t0, t0 + rng.uniform(0.4, 1.2), start, end, start[:3, 2], end[:3, 2],
                           CLEARANCE, rng.uniform(0.1, 0.5))


def test_min_jerk_derivatives_match_finite_differences():
    rng = np.random.default_rng(0)
    h = 1e-6
    for tau in rng.uniform(0.01, 0.99, 50):
        s, ds, dds = min_jerk(tau)
        assert ds == pytest.approx((min_jerk(tau + h)[0] - min_jerk(tau - h)[0]) / (2 * h), abs=1e-6)
        assert dds == pytest.approx((min_jerk(tau + h)[1] - min_jerk(tau - h)[1]) / (2 * h), abs=1e-5)
    assert min_jerk(0.0) == (0.0, 0.0, 0.0) and min_jerk(1.0) == (1.0, 0.0, 0.0)


def test_swing_derivatives_match_finite_differences():
    rng = np.random.default_rng(1)
    h = 1e-6
    for _ in range(20):
        swing = random_swing(rng)
        for t in rng.uniform(swing.t_start, swing.t_end, 10):
            sample, before, after = swing.sample(t), swing.sample(t - h), swing.sample(t + h)
            np.testing.assert_allclose(sample.velocity, (after.position - before.position) / (2 * h), atol=1e-6)
            np.testing.assert_allclose(sample.acceleration, (after.velocity - before.velocity) / (2 * h),
                                       atol=2e-5)
            # omega in the world frame: R(t + h) = exp(omega h) R(t)
            omega = pin.log3(after.rotation @ before.rotation.T) / (2 * h)
            np.testing.assert_allclose(sample.angular_velocity, omega, atol=1e-6)
            np.testing.assert_allclose(sample.angular_acceleration,
                                       (after.angular_velocity - before.angular_velocity) / (2 * h), atol=2e-5)


def test_swing_rests_at_both_ends_on_the_given_placements():
    rng = np.random.default_rng(2)
    for _ in range(20):
        swing = random_swing(rng)
        for t, expected in ((swing.t_start, swing.position_start), (swing.t_end, swing.position_end)):
            sample = swing.sample(t)
            np.testing.assert_allclose(sample.position, expected, atol=1e-12)
            for value in (sample.velocity, sample.acceleration, sample.angular_velocity,
                          sample.angular_acceleration):
                np.testing.assert_allclose(value, 0.0, atol=1e-12)
        np.testing.assert_allclose(swing.sample(swing.t_start).rotation, swing.rotation_start, atol=1e-12)
        np.testing.assert_allclose(swing.sample(swing.t_end).rotation, swing.rotation_end, atol=1e-12)


def test_swing_lifts_and_lands_along_the_contact_normals_and_reaches_the_apex():
    rng = np.random.default_rng(3)
    for _ in range(20):
        swing = random_swing(rng)
        normal_start, normal_end = swing.rotation_start[:, 2], swing.rotation_end[:, 2]
        # Only the lift law runs during the first half of its window (the traverse starts after).
        early = swing.sample(swing.t_start + 0.2 * swing.duration * swing._windows[0][1])
        late = swing.sample(swing.t_end - 0.2 * swing.duration * swing._windows[0][1])
        assert np.linalg.norm(np.cross(early.velocity, normal_start)) < 1e-9 * np.linalg.norm(early.velocity)
        assert early.velocity @ normal_start > 0
        assert np.linalg.norm(np.cross(late.velocity, normal_end)) < 1e-9 * np.linalg.norm(late.velocity)
        assert late.velocity @ normal_end < 0
        heights = [swing.sample(t).position[2] for t in np.linspace(swing.t_start, swing.t_end, 400)]
        expected_apex = max(swing.position_start[2], swing.position_end[2]) + CLEARANCE
        assert max(heights) == pytest.approx(expected_apex, abs=1e-9)


def terrain_height_stair(x: np.ndarray, edge_x: float, low: float, high: float, rising: bool) -> np.ndarray:
    """A single step: ``low`` before the edge and ``high`` after it (or the reverse)."""
    before, after = (low, high) if rising else (high, low)
    return np.where(x < edge_x, before, after)


@pytest.mark.parametrize("rise", [0.10, 0.15, -0.10, -0.15])
@pytest.mark.parametrize("stride", [0.25, 0.3, 0.45])
def test_swing_sole_clears_the_stair_edge(rise, stride):
    # The foot rests with its heel (step up) or its toe (step down) 2 cm from the stair edge,
    # the tightest placement people plan; every sole corner must stay above the terrain.
    z0, z1 = (0.0, rise) if rise > 0 else (-rise, 0.0)
    x0, x1 = 0.0, stride
    edge = x1 - 0.1 - 0.02 if rise > 0 else x0 + 0.1 + 0.02
    swing = SwingTrajectory(0.0, 0.8, transform([x0, 0.0, z0]), transform([x1, 0.0, z1]),
                            np.array([0, 0, 1.0]), np.array([0, 0, 1.0]), CLEARANCE, LIFT_FRACTION)
    for t in np.linspace(0.0, 0.8, 801):
        sample = swing.sample(t)
        corners = sample.position + SOLE_CORNERS @ sample.rotation.T
        ground = terrain_height_stair(corners[:, 0], edge, min(z0, z1), max(z0, z1), rise > 0)
        assert np.all(corners[:, 2] >= ground - 1e-9), f"t = {t:.3f}: sole below the terrain"


def test_swing_between_tilted_stones_turns_in_the_air():
    start_rotation, end_rotation = rotation_from_rpy(0.25, 0.0, 0.0), rotation_from_rpy(-0.2, 0.3, 0.2)
    swing = SwingTrajectory(0.0, 1.0, transform([0.0, 0.1, 0.05], start_rotation),
                            transform([0.35, 0.05, 0.12], end_rotation),
                            start_rotation[:, 2], end_rotation[:, 2], CLEARANCE, LIFT_FRACTION, SOLE_CORNERS)
    lift_end = 0.5 * LIFT_FRACTION  # the traverse (and the rotation) starts here
    for t in np.linspace(0.0, lift_end, 20):
        np.testing.assert_allclose(swing.sample(t).rotation, start_rotation, atol=1e-12)
    for t in np.linspace(1.0 - lift_end, 1.0, 20):
        np.testing.assert_allclose(swing.sample(t).rotation, end_rotation, atol=1e-12)
    # Stones 3 cm larger than the sole on each side: no sole corner above a stone goes into it,
    # and while the sole turns (in the middle of the swing) all of it is above both stones' rims.
    stones = ((swing.position_start, start_rotation), (swing.position_end, end_rotation))
    rims = [centre[2] + np.abs(rotation[2, :2]) @ [0.13, 0.095] for centre, rotation in stones]
    for t in np.linspace(0.0, 1.0, 401):
        sample = swing.sample(t)
        corners = sample.position + SOLE_CORNERS @ sample.rotation.T
        for centre, rotation in stones:
            local = (corners - centre) @ rotation
            above = (np.abs(local[:, 0]) <= 0.13) & (np.abs(local[:, 1]) <= 0.095)
            assert np.all(local[above, 2] >= -1e-9), f"t = {t:.3f}: a sole corner is in a stone"
        if LIFT_FRACTION <= t <= 1.0 - LIFT_FRACTION:
            assert corners[:, 2].min() >= max(rims) + CLEARANCE - 0.03 - 1e-9


def test_swing_rejects_bad_times_and_fractions():
    with pytest.raises(ValueError):
        SwingTrajectory(1.0, 1.0, np.eye(4), np.eye(4), None, None, CLEARANCE, LIFT_FRACTION)
    with pytest.raises(ValueError):
        SwingTrajectory(0.0, 1.0, np.eye(4), np.eye(4), None, None, CLEARANCE, 0.6)


def test_schedule_of_flat_walk_alternates_contacts_and_swings():
    sequence = load_scenario("flat_walk").sequence
    schedule = ContactSchedule(sequence)
    for effector, items in schedule.intervals.items():
        assert isinstance(items[0], ContactInterval) and items[0].t_start == 0.0
        assert isinstance(items[-1], ContactInterval)
        assert items[-1].t_end == pytest.approx(sequence.duration)
        for before, after in zip(items, items[1:]):
            assert before.t_end == pytest.approx(after.t_start)
            assert isinstance(before, ContactInterval) != isinstance(after, ContactInterval)
            if isinstance(after, SwingInterval):
                assert after.start is before.patch
    # Every time: the effector is in contact exactly when the phase says so.
    for t in np.linspace(0.0, sequence.duration, 500, endpoint=False):
        phase = sequence.phase_at(t)
        for effector in sequence.effectors:
            interval = schedule.active(effector, t)
            assert isinstance(interval, ContactInterval) == (effector in phase.effectors)
            if isinstance(interval, ContactInterval):
                np.testing.assert_allclose(interval.patch.position_world,
                                           phase.contact(effector).position_world)
    assert isinstance(schedule.active("left_sole", sequence.duration + 1.0), ContactInterval)


def test_schedule_approaches_from_the_air_and_releases_for_good():
    feet = (ContactPatch("left_sole", np.array([0.0, 0.085, 0.0])),
            ContactPatch("right_sole", np.array([0.0, -0.085, 0.0])))
    hand = ContactPatch("left_gripper", np.array([0.4, 0.3, 0.9]))
    sequence = ContactSequence("talos", (ContactPhase(0.5, feet), ContactPhase(1.0, feet),
                                         ContactPhase(0.8, feet + (hand,)), ContactPhase(0.6, feet),
                                         ContactPhase(0.5, feet)))
    schedule = ContactSchedule(sequence)
    items = schedule.intervals["left_gripper"]
    assert [type(i).__name__ for i in items] == ["SwingInterval", "ContactInterval", "SwingInterval"]
    approach, contact, release = items
    assert (approach.t_start, approach.t_end, approach.start) == (0.5, 1.5, None)
    assert (release.t_start, release.t_end, release.end) == (2.3, 2.9, None)
    assert schedule.active("left_gripper", 0.2) is None and schedule.active("left_gripper", 3.0) is None
    hanging = transform([0.1, 0.45, 0.75])
    reach = swing_trajectory(approach, hanging, CLEARANCE, LIFT_FRACTION)
    np.testing.assert_allclose(reach.sample(0.5).position, [0.1, 0.45, 0.75])
    np.testing.assert_allclose(reach.sample(1.5).position, hand.position_world)
    landing = reach.sample(1.5 - 0.1 * LIFT_FRACTION)  # only the landing law runs: straight down
    np.testing.assert_allclose(landing.velocity[:2], 0.0, atol=1e-12)
    assert landing.velocity[2] < 0 and landing.position[2] > hand.position_world[2]
    rise = swing_trajectory(release, hanging, CLEARANCE, LIFT_FRACTION)
    np.testing.assert_allclose(rise.sample(2.9).position, hand.position_world + [0, 0, CLEARANCE])
