"""Löwner-John ellipsoids, QP (18) and the antipodal direction against known answers."""

import numpy as np
import pytest

from centroidal_lpg.cwc.direction import antipodal_direction, initial_direction, plane_basis
from centroidal_lpg.cwc.ellipsoid import minimum_volume_ellipsoid
from centroidal_lpg.exceptions import SolverError


def regular_polygon(sides: int, radius: float = 1.0, phase: float = 0.0) -> np.ndarray:
    angles = phase + 2 * np.pi * np.arange(sides) / sides
    return radius * np.column_stack([np.cos(angles), np.sin(angles)])


@pytest.mark.parametrize("centred", [False, True])
def test_square_gives_its_circumscribed_circle(centred):
    square = np.array([[1.0, 1.0], [1.0, -1.0], [-1.0, -1.0], [-1.0, 1.0]])
    ellipsoid = minimum_volume_ellipsoid(square, centred=centred, eps=1e-10)
    assert ellipsoid.converged
    np.testing.assert_allclose(ellipsoid.shape, 0.5 * np.eye(2), atol=1e-8)
    np.testing.assert_allclose(ellipsoid.centre, 0.0, atol=1e-8)


@pytest.mark.parametrize("sides", [3, 5, 6, 7, 12])
def test_regular_polygon_gives_circumscribed_circle_with_its_centre(sides):
    centre = np.array([0.3, -1.2])
    rotation = np.array([[np.cos(0.4), -np.sin(0.4)], [np.sin(0.4), np.cos(0.4)]])
    points = regular_polygon(sides, 2.5, 0.1) @ rotation.T + centre
    ellipsoid = minimum_volume_ellipsoid(points, eps=1e-10)
    np.testing.assert_allclose(ellipsoid.shape, np.eye(2) / 2.5 ** 2, atol=1e-7)
    np.testing.assert_allclose(ellipsoid.centre, centre, atol=1e-7)


def test_simplex_gives_steiner_ellipsoid():
    """The Löwner-John ellipsoid of a simplex is centred at its centroid with
    A = (1/n) (sum (v - c)(v - c)^T / (n + 1))^-1 (uniform weights)."""
    rng = np.random.default_rng(3)
    vertices = rng.normal(size=(5, 4))
    ellipsoid = minimum_volume_ellipsoid(vertices, eps=1e-10)
    centroid = vertices.mean(axis=0)
    offsets = vertices - centroid
    np.testing.assert_allclose(ellipsoid.centre, centroid, atol=1e-8)
    np.testing.assert_allclose(ellipsoid.shape, np.linalg.inv(offsets.T @ offsets / 5) / 4, rtol=1e-6)


def test_affine_equivariance_and_optimality_on_random_points():
    rng = np.random.default_rng(7)
    for _ in range(5):
        points = rng.normal(size=(30, 5))
        transform = rng.normal(size=(5, 5)) + 3 * np.eye(5)
        shift = rng.normal(size=5)
        base = minimum_volume_ellipsoid(points, eps=1e-10)
        moved = minimum_volume_ellipsoid(points @ transform.T + shift, eps=1e-10)
        np.testing.assert_allclose(moved.centre, transform @ base.centre + shift, atol=1e-5)
        inverse = np.linalg.inv(transform)
        np.testing.assert_allclose(moved.shape, inverse.T @ base.shape @ inverse, rtol=1e-4, atol=1e-7)
        assert base.contains(points).all()
        # Optimality: the touching points carry the weights, omega_j = k there.
        offsets = points - base.centre
        reach = np.einsum("mi,ij,mj->m", offsets, base.shape, offsets)
        assert reach.max() == pytest.approx(1.0)
        assert reach[base.weights > 1e-6].min() > 1.0 - 1e-5


def test_centred_and_free_agree_on_symmetric_sets_and_differ_otherwise():
    rng = np.random.default_rng(11)
    half = rng.normal(size=(8, 3))
    symmetric = np.vstack([half, -half])
    free = minimum_volume_ellipsoid(symmetric, eps=1e-10)
    centred = minimum_volume_ellipsoid(symmetric, centred=True, eps=1e-10)
    np.testing.assert_allclose(free.shape, centred.shape, rtol=1e-6)
    shifted = symmetric + [0.5, 0.0, 0.0]
    assert minimum_volume_ellipsoid(shifted, centred=True).volume_factor() > \
        minimum_volume_ellipsoid(shifted).volume_factor() * 1.01


def test_degenerate_points_are_refused():
    with pytest.raises(ValueError):
        minimum_volume_ellipsoid(np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]))


def test_initial_direction_is_the_mean_for_a_symmetric_pyramid():
    rays = np.array([[1.0, 0.0, 1.0], [-1.0, 0.0, 1.0], [0.0, 1.0, 1.0], [0.0, -1.0, 1.0]]).T
    rays /= np.linalg.norm(rays, axis=0)
    np.testing.assert_allclose(initial_direction(rays), [0.0, 0.0, 1.0], atol=1e-7)


def test_initial_direction_cuts_every_ray_of_random_pointed_cones():
    rng = np.random.default_rng(5)
    for _ in range(20):
        axis = rng.normal(size=6)
        axis /= np.linalg.norm(axis)
        rays = axis[:, None] + 0.8 * rng.normal(size=(6, 24)) / np.sqrt(6)
        rays = rays[:, rays.T @ axis > 0.05]
        rays /= np.linalg.norm(rays, axis=0)
        direction = initial_direction(rays)
        assert np.linalg.norm(direction) == pytest.approx(1.0)
        assert (rays.T @ direction).min() > 0.0


def test_initial_direction_refuses_a_cone_containing_a_line():
    rays = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]]).T
    with pytest.raises(SolverError):
        initial_direction(rays)


def test_antipodal_points_recover_the_axis_of_an_obliquely_cut_circular_cone():
    """A circular cone of axis a cut by a plane of normal d != a: the ellipse
    of the cut is not centred on d, and the antipodal construction must give a."""
    rng = np.random.default_rng(2)
    dim = 4
    axis = rng.normal(size=dim)
    axis /= np.linalg.norm(axis)
    around = plane_basis(axis)
    circle = rng.normal(size=(400, dim - 1))
    circle /= np.linalg.norm(circle, axis=1, keepdims=True)
    rays = (axis[:, None] + 0.6 * around @ circle.T)  # boundary rays of the cone
    tilt = around[:, 0]
    direction = (axis + 0.25 * tilt) / np.linalg.norm(axis + 0.25 * tilt)
    plane = plane_basis(direction)
    points = (rays / (direction @ rays)).T @ plane
    ellipse = minimum_volume_ellipsoid(points, eps=1e-10)
    assert np.linalg.norm(ellipse.centre) > 1e-2  # the cut is off-centre
    recovered = antipodal_direction(direction, plane, ellipse)
    np.testing.assert_allclose(recovered, axis, atol=2e-3)


def test_warm_start_gives_the_same_ellipsoid_in_fewer_iterations():
    rng = np.random.default_rng(8)
    points = rng.normal(size=(32, 5))
    cold = minimum_volume_ellipsoid(points, eps=1e-9)
    nearby = minimum_volume_ellipsoid(points + 0.01 * rng.normal(size=points.shape), eps=1e-9)
    warm = minimum_volume_ellipsoid(points, eps=1e-9, weights=nearby.weights)
    np.testing.assert_allclose(warm.shape, cold.shape, rtol=1e-5, atol=1e-8)
    np.testing.assert_allclose(warm.centre, cold.centre, atol=1e-6)
    assert warm.iterations < cold.iterations
