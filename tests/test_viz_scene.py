"""Scene building without ROS: TF tree vs Pinocchio, marker geometry."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from centroidal_lpg.robot import load_robot
from centroidal_lpg.scenario import Box, load_scenario
from centroidal_lpg.contacts import rotation_from_rpy
from centroidal_lpg.viz.bag import compose_tf
from centroidal_lpg.viz.kinematics import (LinkKinematics, actuated_joint_names, joint_positions_from_q,
                                           q_from_joint_state)
from centroidal_lpg.viz.markers import (MarkerAction, MarkerType, contact_markers, cone_triangles,
                                        force_markers, friction_cone_markers, terrain_markers)
from centroidal_lpg.viz.meshes import parse_visuals, resolve_mesh_uri, robot_description, robot_mesh_markers
from centroidal_lpg.viz.scene import SceneBuilder


def random_configurations(robot, count: int, seed: int) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    samples = []
    for _ in range(count):
        q = pin.randomConfiguration(robot.model, -np.ones(robot.model.nq), np.ones(robot.model.nq))
        q[:3] = rng.uniform(-2.0, 2.0, 3)
        samples.append(q)
    return samples


@pytest.mark.parametrize("name", ["talos", "solo12"])
def test_tf_tree_composes_to_pinocchio_placements(name):
    robot = load_robot(name)
    kinematics = LinkKinematics(robot.model)
    pin.seed(3)
    for q in random_configurations(robot, 10, seed=3):
        edges = {e.child: (e.parent, e.transform_child_to_parent) for e in kinematics.edges(q)}
        world = compose_tf(edges)
        pin.framesForwardKinematics(robot.model, robot.data, q)
        for link, frame_id in kinematics.link_frame_ids.items():
            np.testing.assert_allclose(world[link], robot.data.oMf[frame_id].homogeneous, rtol=0.0, atol=1e-12)


def test_static_edges_do_not_move_and_dynamic_ones_do():
    robot = load_robot("talos")
    kinematics = LinkKinematics(robot.model)
    pin.seed(4)
    q_a, q_b = random_configurations(robot, 2, seed=4)
    edges_a = {e.child: e for e in kinematics.edges(q_a)}
    edges_b = {e.child: e for e in kinematics.edges(q_b)}
    assert any(e.static for e in edges_a.values())
    assert kinematics.root_links == ("base_link",)
    for child, edge in edges_a.items():
        moved = np.abs(edge.transform_child_to_parent - edges_b[child].transform_child_to_parent).max()
        assert (moved < 1e-12) == edge.static, child


def test_joint_state_round_trip():
    robot = load_robot("talos")
    pin.seed(5)
    for q in random_configurations(robot, 5, seed=5):
        names = actuated_joint_names(robot.model)
        q_back = q_from_joint_state(robot.model, names, joint_positions_from_q(robot.model, q), q[:3], q[3:7],
                                    robot.q_reference)
        np.testing.assert_allclose(q_back, q, rtol=0.0, atol=1e-14)


def test_contact_markers_sit_on_the_soles():
    robot = load_robot("talos")
    sequence = load_scenario("flat_walk").sequence
    for time in np.linspace(0.0, sequence.duration, 9):
        phase = sequence.phase_at(time)
        active = [m for m in contact_markers(sequence, robot.config, time) if m.ns == "active"]
        assert len(active) == len(phase.contacts)
        for marker, patch in zip(active, phase.contacts):
            assert marker.type == MarkerType.TRIANGLE_LIST and len(marker.points) == 6
            local = (marker.points - patch.position_world) @ patch.rotation_world
            effector = robot.config.effectors[patch.effector]
            np.testing.assert_allclose(np.abs(local[:, :2]).max(axis=0), [effector.half_length, effector.half_width])
            # Two triangles covering the sole: total area = sole area.
            a, b, c = marker.points[0::3], marker.points[1::3], marker.points[2::3]
            area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).sum()
            assert area == pytest.approx(4 * effector.half_length * effector.half_width)
    planned = [m for m in contact_markers(sequence, robot.config, 0.0) if m.ns == "planned"]
    placements = {(p.effector, tuple(p.position_world)) for ph in sequence.phases for p in ph.contacts}
    assert len(planned) == len(placements)


def test_friction_cone_opening_matches_mu():
    rng = np.random.default_rng(6)
    for _ in range(20):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        half_angle = rng.uniform(0.1, 1.0)
        apex = rng.normal(size=3)
        triangles = cone_triangles(apex, axis, half_angle, 0.1).reshape(-1, 3, 3)
        np.testing.assert_allclose(triangles[:, 0], np.tile(apex, (len(triangles), 1)))
        for rim in triangles[:, 1]:
            direction = rim - apex
            angle = np.arccos(direction @ axis / np.linalg.norm(direction))
            assert angle == pytest.approx(half_angle)
            assert direction @ axis == pytest.approx(0.1)
    robot = load_robot("talos")
    sequence = load_scenario("flat_walk").sequence
    cones = friction_cone_markers(sequence, robot.config, 0.0)
    assert len(cones) == 8  # 4 corners x 2 soles in double support


def test_force_arrows_scale_with_magnitude():
    rng = np.random.default_rng(7)
    points = rng.normal(size=(10, 3))
    forces = rng.normal(scale=300.0, size=(10, 3))
    forces[0] = 0.1  # below the threshold: not drawn
    arrows = force_markers(points, forces, newtons_per_metre=500.0)
    assert len(arrows) == 9
    for arrow, point, force in zip(arrows, points[1:], forces[1:]):
        np.testing.assert_allclose(arrow.points[0], point)
        np.testing.assert_allclose(arrow.points[1] - arrow.points[0], force / 500.0)


def test_terrain_boxes():
    box = Box(np.array([1.0, 0.0, 0.05]), rotation_from_rpy(0.0, 0.0, 0.3), np.array([0.3, 0.4, 0.1]))
    (marker,) = terrain_markers([box])
    assert marker.type == MarkerType.CUBE
    np.testing.assert_allclose(marker.scale, box.size)
    x, y, z, w = marker.quaternion_xyzw
    assert 2 * np.arctan2(z, w) == pytest.approx(0.3)


def test_robot_description_meshes_resolve_and_embed():
    robot = load_robot("talos")
    urdf = robot_description(robot.config.urdf_path)
    visuals = parse_visuals(urdf)
    meshes = [v for v in visuals if v.geometry == "mesh"]
    assert meshes and all(v.uri.startswith("file://") for v in meshes)
    assert all(resolve_mesh_uri(v.uri) is not None for v in meshes)
    # A path of another machine resolves through its share/ part.
    foreign = "file:///home/someone/ws/install/share/" + meshes[0].uri.split("/share/", 1)[1]
    assert resolve_mesh_uri(foreign) == resolve_mesh_uri(meshes[0].uri)
    # The package:// form resolves here too (example-robot-data's share/).
    builder = SceneBuilder(robot)
    package_visuals = [v for v in parse_visuals(builder.robot_description(package_uris=True)) if v.geometry == "mesh"]
    assert all(v.uri.startswith("package://") for v in package_visuals)
    assert [resolve_mesh_uri(v.uri) for v in package_visuals] == [resolve_mesh_uri(v.uri) for v in meshes]
    markers = robot_mesh_markers(urdf, max_faces=100)
    assert len(markers) == len(visuals)
    links = {f.name for f in robot.model.frames}
    for marker in markers:
        assert marker.frame_locked and marker.frame_id in links
        assert len(marker.points) % 3 == 0 and len(marker.points) > 0
    # Decimation: the 159k triangles of TALOS's visuals come down by > 20x.
    assert sum(len(m.points) // 3 for m in markers) < 159_000 / 20


def test_scene_frame_content():
    robot = load_robot("talos")
    scenario = load_scenario("flat_walk")
    builder = SceneBuilder(robot)
    builder.set_sequence(scenario.sequence, start_time=10.0)
    reference = robot.com(robot.q_reference) + 0.01
    frame = builder.frame(10.5, robot.q_reference, reference_com=reference)
    for markers in frame.markers.values():
        assert markers[0].action == MarkerAction.DELETEALL
    np.testing.assert_allclose(frame.realised_com, robot.com(robot.q_reference), rtol=0.0, atol=1e-12)
    spheres = {m.ns: m for m in frame.markers["markers/com"] if m.type == MarkerType.SPHERE}
    np.testing.assert_allclose(spheres["reference"].position, reference)
    assert all(not e.static for e in frame.tf)
    assert {e.child for e in frame.tf} | {e.child for e in builder.static_tf()} == set(builder.kinematics.links)
