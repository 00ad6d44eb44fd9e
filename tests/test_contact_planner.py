"""Contact planner (issue 22): terrain validation, reach from the proxy, the plans' properties."""

from __future__ import annotations

import math

import numpy as np
import pytest

from centroidal_lpg.contacts import ContactPatch
from centroidal_lpg.experiments.debris import debris_crossing_dict
from centroidal_lpg.robot import load_robot_config
from contact_planner import (PlannerSettings, PlanningError, RobotReach, SurfacePlanner, TerrainError,
                             make_surface, make_terrain)
from contact_planner.planner import yaw_of
from contact_planner.reach import common_com
from centroidal_lpg.experiments.debris_terrain import debris_terrain
from contact_planner.scenarios import standing_start, stairs_goal, stairs_terrain
from contact_planner.terrain import MAX_SURFACES, MAX_VERTICES
from proxy_learning import KinematicProxy

SQUARE = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]]
PENTAGRAM = [[math.cos(a), math.sin(a), 0.0] for a in np.arange(0, 5) * 4 * math.pi / 5]


@pytest.fixture(scope="module")
def config():
    return load_robot_config("talos")


@pytest.fixture(scope="module")
def reach():
    return RobotReach.load("talos")


@pytest.fixture(scope="module")
def planner(config, reach):
    return SurfacePlanner(config, reach)


# --- terrain -------------------------------------------------------------------

@pytest.mark.parametrize("vertices, what, where", [
    ([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0.5, 1.5, 0.05], [0, 1, 0]], "non_planar", "surface.vertices[3]"),
    ([[0, 0, 0], [2, 0, 0], [2, 2, 0], [1, 0.5, 0], [0, 2, 0]], "non_convex", "surface.vertices[3]"),
    ([[0, 0, 0], [1, 1, 0], [1, 0, 0], [0, 1, 0]], "non_convex", "surface.vertices"),  # a bow tie
    (PENTAGRAM, "non_convex", "surface.vertices"),  # every turn alike, but it winds twice
    ([[0, 0, 0], [1, 0, 0], [float("nan"), 1, 0]], "non_finite", "surface.vertices[2]"),
    ([[0, 0, 0], [1, 0, 0], [float("inf"), 1, 0]], "non_finite", "surface.vertices[2]"),
    ([], "empty", "surface.vertices"),
    ([[0, 0, 0], [1, 0, 0]], "degenerate", "surface.vertices"),
    ([[0, 0, 0], [1, 0, 0], [2, 0, 0]], "degenerate", "surface.vertices"),
    ([[0, 0, 0], [0, 0, 0], [1, 0, 0], [0, 1, 0]], "degenerate", "surface.vertices[0]"),
    ([[0, 0], [1, 0], [0, 1]], "bad_field", "surface.vertices"),
])
def test_bad_polygons_are_refused_with_what_where_why(vertices, what, where):
    with pytest.raises(TerrainError) as caught:
        make_surface(vertices)
    assert (caught.value.what, caught.value.where) == (what, where)
    assert caught.value.why and what in str(caught.value)


def test_too_many_vertices_and_surfaces_empty_terrain_bad_friction_unknown_effector():
    circle = [[math.cos(a), math.sin(a), 0.0] for a in np.linspace(0, 2 * math.pi, MAX_VERTICES + 1, endpoint=False)]
    with pytest.raises(TerrainError, match="too_many_vertices"):
        make_surface(circle)
    make_surface(circle[::2])  # a convex polygon below the limit passes
    with pytest.raises(TerrainError) as caught:
        make_terrain([{"vertices": SQUARE}] * (MAX_SURFACES + 1))
    assert caught.value.what == "too_many_surfaces"
    with pytest.raises(TerrainError) as caught:
        make_terrain([])
    assert caught.value.what == "empty"
    with pytest.raises(TerrainError) as caught:
        make_terrain([{"vertices": SQUARE}, {"vertices": SQUARE, "friction": -0.1}])
    assert (caught.value.what, caught.value.where) == ("bad_friction", "surfaces[1].friction")
    with pytest.raises(TerrainError) as caught:
        make_terrain([{"vertices": SQUARE, "effectors": ["left_sole", "tail"]}], ("left_sole", "right_sole"))
    assert (caught.value.what, caught.value.where) == ("unknown_effector", "surfaces[0].effectors[1]")


def test_winding_is_normalised_and_the_normal_points_up():
    clockwise = make_surface(SQUARE[::-1])
    assert np.allclose(clockwise.normal_world, [0, 0, 1])
    assert clockwise.contains([0.5, 0.5, 0.0], margin=0.49) and not clockwise.contains([0.5, 0.5, 0.0], margin=0.51)
    assert not clockwise.contains([0.5, 0.5, 0.01])  # off the plane
    wall = make_surface([[0, 0, 0], [0, 0, 1], [0, 1, 1], [0, 1, 0]])  # vertical: the winding decides
    assert np.allclose(np.abs(wall.normal_world), [1, 0, 0])


# --- reach from the proxy -------------------------------------------------------

def test_reach_polytopes_bound_the_proxy_high_density_region(reach):
    proxy = KinematicProxy.load("talos")
    for name, polytope in reach.polytopes.items():
        draws = proxy.effectors[name].sample(20000, np.random.default_rng(7))  # not the polytope's seed
        dense = draws[proxy.effectors[name].logpdf(draws) >= polytope.log_density_floor]
        assert polytope.contains(dense).mean() > 0.995, name  # the region it bounds
        assert polytope.contains(draws).mean() >= polytope.mass - 0.01, name
        assert polytope.contains(polytope.center[None])[0]
    again = RobotReach.load("talos")
    assert all(np.array_equal(again.polytopes[n].offsets, p.offsets) for n, p in reach.polytopes.items())


def test_the_proxy_decides_how_high_a_step_can_rise(config):
    terrain = stairs_terrain(steps=1, rise=0.25)
    tight = SurfacePlanner(config, RobotReach.load("talos", mass=0.5))
    with pytest.raises(PlanningError) as caught:
        tight.plan(terrain, standing_start(), stairs_goal(steps=1))
    assert caught.value.reason == "infeasible"
    plan = SurfacePlanner(config, RobotReach.load("talos", mass=0.9)).plan(terrain, standing_start(),
                                                                           stairs_goal(steps=1))
    assert max(s.patch.position_world[2] for s in plan.steps) == pytest.approx(0.25)


def test_the_reach_admits_every_support_of_the_table2_crossings(reach):
    """The OCP and IK solve these crossings (Table II): the planner's reach must not rule them out."""
    from centroidal_lpg.experiments.debris import debris_scenario

    tight = RobotReach.load("talos", mass=0.5)
    ruled_out = 0
    for set_name in ("simple", "difficult"):
        for seed in range(5):
            supports = [[(p.effector, p.position_world, p.rotation_world) for p in phase.contacts]
                        for phase in debris_scenario(set_name, seed).sequence.phases]
            assert all(common_com(reach, contacts)[1] >= 0.0 for contacts in supports), (set_name, seed)
            ruled_out += any(common_com(tight, contacts)[1] < 0.0 for contacts in supports)
    assert ruled_out >= 3  # the 50 % region is too small for Table II's tilted stones


# --- plans -----------------------------------------------------------------------

def _check_plan(plan, terrain, reach, config, goal, settings=PlannerSettings()):
    """Every property a plan promises, checked from the outside."""
    sequence = plan.to_sequence()  # contact_sequence's validation passes
    assert [s.effector for s in plan.steps] == [("right_sole", "left_sole")[k % 2] for k in range(len(plan.steps))]
    current = {p.effector: p for p in plan.start}
    for step in plan.steps:
        surface = terrain.surfaces[step.surface]
        corners = step.patch.points_world(config.effectors[step.effector].points_in_contact_frame)
        for corner in corners:  # the whole sole, with the margin
            assert surface.contains(corner, margin=settings.sole_margin - 1e-6), (step, corner)
        assert np.allclose(step.patch.normal_world, surface.normal_world)
        old = current[step.effector].position_world
        assert np.linalg.norm(step.patch.position_world - old) <= config.reach.max_step_length
        current[step.effector] = step.patch
        for patch in current.values():  # the planner's CoM is in every contact's tilted proxy polytope
            local = patch.rotation_world.T @ (step.com_world - patch.position_world)
            assert reach.polytopes[patch.effector].contains(local[None], tolerance=1e-6)[0]
        left, right = current["left_sole"], current["right_sole"]
        heading = yaw_of(left.rotation_world)
        side = np.array([-math.sin(heading), math.cos(heading), 0.0])
        assert (left.position_world - right.position_world) @ side >= settings.min_lateral - 1e-6
    for phase in sequence.phases:  # and independently: some CoM lies in every polytope of every phase
        _, depth = common_com(reach, [(p.effector, p.position_world, p.rotation_world) for p in phase.contacts])
        assert depth >= -1e-7
    centre = np.mean([p.position_world[:2] for p in sequence.phases[-1].contacts], axis=0)
    assert np.all(np.abs(centre - goal) <= settings.goal_tolerance + 1e-6)


@pytest.mark.parametrize("rise", [0.10, 0.15])
def test_stairs_are_climbed_one_tread_per_step(planner, reach, config, rise):
    terrain = stairs_terrain(rise=rise)
    plan = planner.plan(terrain, standing_start(), stairs_goal())
    _check_plan(plan, terrain, reach, config, stairs_goal())
    heights = [s.patch.position_world[2] for s in plan.steps]
    assert max(heights) == pytest.approx(6 * rise)
    rises = np.diff([0.0] + [s.patch.position_world[2] for s in plan.steps if s.effector == "right_sole"])
    assert np.all(rises <= rise + 1e-9)


@pytest.mark.parametrize("set_name, seed", [("simple", 0), ("simple", 1), ("difficult", 0), ("difficult", 1)])
def test_debris_planned_from_the_stones_only(planner, reach, config, set_name, seed):
    terrain, goal, generated = debris_terrain(set_name, seed)
    plan = planner.plan(terrain, standing_start(), goal)
    _check_plan(plan, terrain, reach, config, goal)
    ground = len(terrain.surfaces) - 1
    assert all(s.surface != ground for s in plan.steps[-2:])  # at rest on stones
    assert sum(s.surface != ground for s in plan.steps) >= 4
    # the planner did not see the generator's footholds: its own differ
    generated_xyz = np.array([s["xyz"] for s in generated["steps"]])
    ours = np.array([s.patch.position_world for s in plan.steps])
    assert len(ours) != len(generated_xyz) or not np.allclose(ours, generated_xyz, atol=1e-3)


def test_a_gap_too_wide_is_reported_infeasible(planner):
    near = {"vertices": [[-0.3, -0.4, 0], [0.3, -0.4, 0], [0.3, 0.4, 0], [-0.3, 0.4, 0]]}
    far = {"vertices": [[1.9, -0.4, 0], [2.6, -0.4, 0], [2.6, 0.4, 0], [1.9, 0.4, 0]]}  # a 1.6 m gap
    with pytest.raises(PlanningError) as caught:
        planner.plan(make_terrain([near, far]), standing_start(), [2.2, 0.0])
    assert caught.value.reason == "infeasible" and "2.2" in caught.value.detail
    stepping_stone = {"vertices": [[0.9, -0.4, 0], [1.3, -0.4, 0], [1.3, 0.4, 0], [0.9, 0.4, 0]]}
    plan = planner.plan(make_terrain([near, far, stepping_stone]), standing_start(), [2.2, 0.0])
    assert 2 in {s.surface for s in plan.steps}  # across on the stone in the middle


def test_start_off_terrain_goal_off_terrain_and_bad_goal(planner):
    floor = make_terrain([{"vertices": [[-0.5, -0.5, 0], [0.5, -0.5, 0], [0.5, 0.5, 0], [-0.5, 0.5, 0]]}])
    with pytest.raises(PlanningError) as caught:
        planner.plan(floor, standing_start(x=2.0), [0.0, 0.0])
    assert caught.value.reason == "start_off_terrain" and caught.value.effector in ("left_sole", "right_sole")
    with pytest.raises(PlanningError) as caught:
        planner.plan(floor, standing_start(), [3.0, 0.0])
    assert caught.value.reason == "infeasible"
    with pytest.raises(PlanningError) as caught:
        planner.plan(floor, standing_start(), [float("nan"), 0.0])
    assert caught.value.reason == "bad_goal"
    with pytest.raises(PlanningError) as caught:
        planner.plan(floor, [ContactPatch("left_sole", np.array([0.0, 0.085, 0.0]))], [0.3, 0.0])
    assert caught.value.reason == "bad_start"


def test_effectors_allowed_per_surface_are_respected(planner):
    floor = {"vertices": [[-0.3, -0.4, 0], [0.3, -0.4, 0], [0.3, 0.4, 0], [-0.3, 0.4, 0]]}
    left_lane = {"vertices": [[0.3, 0.0, 0], [1.5, 0.0, 0], [1.5, 0.4, 0], [0.3, 0.4, 0]], "effectors": ["left_sole"]}
    right_lane = {"vertices": [[0.3, -0.4, 0], [1.5, -0.4, 0], [1.5, 0.0, 0], [0.3, 0.0, 0]],
                  "effectors": ["right_sole"]}
    plan = planner.plan(make_terrain([floor, left_lane, right_lane]), standing_start(), [1.2, 0.0])
    for step in plan.steps:
        assert step.surface == 0 or step.surface == (1 if step.effector == "left_sole" else 2)
    with pytest.raises(PlanningError) as caught:  # no lane for the right foot: it cannot leave the floor
        planner.plan(make_terrain([floor, left_lane]), standing_start(), [1.2, 0.0])
    assert caught.value.reason == "infeasible"


def test_plan_round_trips_through_the_scenario_form(planner):
    from centroidal_lpg.scenario import scenario_from_dict

    terrain, goal, _ = debris_terrain("simple", 2)
    plan = planner.plan(terrain, standing_start(), goal)
    sequence = scenario_from_dict(plan.to_scenario_dict()).sequence
    direct = plan.to_sequence()
    assert len(sequence.phases) == len(direct.phases)
    for a, b in zip(sequence.phases, direct.phases):
        assert a.duration == pytest.approx(b.duration)
        for pa, pb in zip(a.contacts, b.contacts):
            assert np.allclose(pa.position_world, pb.position_world, atol=1e-6)
            assert np.allclose(pa.rotation_world, pb.rotation_world, atol=1e-5)
            assert pa.friction_coefficient == pytest.approx(pb.friction_coefficient)


def test_the_cli_plans_exp2s_stairs_into_exp2s_footholds(tmp_path):
    from centroidal_lpg.scenario import load_scenario
    from contact_planner.__main__ import main

    out = tmp_path / "planned.yaml"
    assert main(["config/terrains/exp2_stairs.yaml", "-o", str(out)]) == 0
    planned, written = load_scenario(str(out)).sequence, load_scenario("exp2_stairs").sequence
    assert planned.duration == pytest.approx(written.duration)  # Exp. 2's timing, 12 steps
    for a, b in zip(planned.phases, written.phases):
        assert {p.effector for p in a.contacts} == {p.effector for p in b.contacts}
        for patch in a.contacts:
            # Exp. 2's tread centres; on the top landing 1 cm further in (where the clearance reward saturates)
            assert np.allclose(patch.position_world, b.contact(patch.effector).position_world, atol=0.0105)
    bad = tmp_path / "bad.yaml"
    bad.write_text("goal: {xy: [1.0, 0.0]}\nsurfaces: [{vertices: [[0, 0, 0], [1, 0, 0]]}]\n")
    assert main([str(bad)]) == 1
