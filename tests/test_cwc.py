"""Quadratic CWC (paper Sec. IV): inner/outer guarantees against the exact
cone, symmetry, flatness, order independence, degenerate sets, OCP forms."""

import casadi as ca
import numpy as np
import pytest

from centroidal_lpg.cwc import (ExactCwc, QuadraticCwc, build_quadratic_cwc, casadi_margin, inscribed_alpha,
                                linear_cwc, make_contact_set, sphere_directions, tune_alpha, wrench_map)
from centroidal_lpg.cwc.direction import plane_basis
from centroidal_lpg.cwc.examples import talos_stance
from centroidal_lpg.cwc.rays import rotation_contact_to_world, wrench_rays, wrench_span
from centroidal_lpg.exceptions import SolverError
from centroidal_lpg.robot import load_robot_config

UP = np.array([0.0, 0.0, 1.0])


def cone_of(contacts, alpha=0.3) -> QuadraticCwc:
    return build_quadratic_cwc(contacts.points_world, contacts.normals_world, contacts.mu, alpha,
                               contacts.reference_point)


def random_contacts(seed: int, count: int):
    rng = np.random.default_rng(seed)
    normals = UP + 0.4 * rng.normal(size=(count, 3))
    return make_contact_set(rng.uniform(-0.5, 0.5, size=(count, 3)), normals, rng.uniform(0.3, 0.9, count),
                            rng.uniform(-0.2, 0.2, 3) + [0.0, 0.0, 0.8])


def two_points():
    return make_contact_set([[0.1, 0.2, 0.0], [0.4, -0.3, 0.3]], [[0.0, 0.1, 1.0], [-0.5, 0.2, 1.0]], [0.5, 0.7],
                            [0.2, 0.0, 0.9])


def one_point():
    return make_contact_set([[0.1, 0.2, 0.0]], [[0.2, 0.0, 1.0]], 0.6, [0.0, 0.0, 0.8])


CASES = {
    "talos 2": lambda: talos_stance(2).contacts,
    "talos 3": lambda: talos_stance(3).contacts,
    "talos 4": lambda: talos_stance(4).contacts,
    "random 5": lambda: random_contacts(1, 5),
    "two points": two_points,
    "one point": one_point,
}


def exact_samples(contacts, count: int, seed: int) -> np.ndarray:
    """Wrenches of random force distributions, most forces on their cone's boundary."""
    rng = np.random.default_rng(seed)
    rotations = [rotation_contact_to_world(n) for n in contacts.normals_world]
    wrenches = []
    for _ in range(count):
        forces = []
        for rotation, mu in zip(rotations, contacts.mu):
            angle = rng.uniform(0, 2 * np.pi)
            spread = mu if rng.uniform() < 0.7 else mu * np.sqrt(rng.uniform())
            weight = rng.exponential() if rng.uniform() < 0.8 else 1e-3 * rng.uniform()
            forces.append(weight * rotation @ [spread * np.cos(angle), spread * np.sin(angle), 1.0])
        wrenches.append(wrench_map(contacts) @ np.concatenate(forces))
    return np.array(wrenches)


@pytest.fixture(scope="module")
def built():
    out = {}
    for name, make in CASES.items():
        contacts = make()
        out[name] = (contacts, cone_of(contacts), ExactCwc(contacts))
    return out


@pytest.mark.parametrize("name", list(CASES))
def test_structure(built, name):
    contacts, cone, _ = built[name]
    r = cone.rank
    assert r == {"two points": 5, "one point": 3}.get(name, 6)
    np.testing.assert_allclose(cone.basis.T @ cone.basis, np.eye(r), atol=1e-12)
    assert np.linalg.norm(cone.direction) == pytest.approx(1.0)
    np.testing.assert_allclose(cone.shape, cone.shape.T, atol=1e-12)
    assert np.linalg.eigvalsh(cone.shape).min() > -1e-10
    np.testing.assert_allclose(cone.shape @ cone.direction, 0.0, atol=1e-9)
    assert cone.centre_offset <= 1e-3
    assert 1.0 <= cone.outer_inflation < 1.5
    # every ray of the linearised cones is inside the outer cone
    rays = wrench_rays(contacts).T
    assert cone.contains(rays, alpha=1.0).all()


@pytest.mark.parametrize("name", list(CASES))
def test_inner_cone_at_one_fifth_is_inside_the_exact_cwc(built, name):
    contacts, cone, exact = built[name]
    directions = sphere_directions(60, cone.rank - 1, seed=4)
    rng = np.random.default_rng(9)
    for alpha in (0.2, cone.guaranteed_alpha):
        boundary = cone.boundary(directions, alpha)
        assert np.allclose(cone.margin(boundary, alpha), 0.0, atol=1e-9)
        # boundary points, and interior points at random depth and scale
        interior = (cone.direction_wrench + rng.uniform(size=(60, 1)) * (boundary - cone.direction_wrench)) \
            * rng.exponential(size=(60, 1))
        for wrench in np.vstack([boundary, interior]):
            assert cone.contains(wrench, alpha)
            assert exact.contains(wrench), (alpha, wrench)


@pytest.mark.parametrize("name", list(CASES))
def test_every_exact_wrench_is_inside_the_outer_cone(built, name):
    contacts, cone, exact = built[name]
    samples = exact_samples(contacts, 400, seed=21)
    assert cone.contains(samples, alpha=1.0, tol=1e-9).all()
    assert all(exact.contains(w) for w in samples[:20])


@pytest.mark.parametrize("name", ["talos 2", "talos 3", "random 5", "two points"])
def test_guaranteed_alpha_is_certified_against_the_linear_cwc(built, name):
    """John's theorem, checked on the exact facets: K(guaranteed_alpha) is
    inside the cone of the rays."""
    contacts, cone, _ = built[name]
    linear = linear_cwc(contacts.points_world, contacts.normals_world, contacts.mu, contacts.reference_point)
    largest = inscribed_alpha(cone, linear)
    assert largest >= cone.guaranteed_alpha * (1 - 1e-6)
    assert cone.guaranteed_alpha > 0.8 / (cone.rank - 1)
    # and it is tight-ish: K(alpha) leaves the linear cone a bit above
    directions = sphere_directions(500, cone.rank - 1, seed=1)
    assert not linear.contains(cone.boundary(directions, 1.0)).all()


def test_symmetric_contact_set_gives_a_centred_ellipse_at_once():
    """Two flat feet side by side, torques about a point above their centre:
    the rays' section is centrally symmetric, so the first Löwner-John
    ellipsoid is centred on the QP (18) direction, and 1/sqrt(5) holds."""
    sole = load_robot_config("talos").effectors["left_sole"].points_in_contact_frame
    points = np.vstack([sole + [0.0, 0.1, 0.0], sole + [0.0, -0.1, 0.0]])
    contacts = make_contact_set(points, np.tile(UP, (8, 1)), 0.4, [0.0, 0.0, 0.9])
    cone = cone_of(contacts)
    assert cone.direction_updates == 0
    assert cone.centre_offset < 1e-9
    # the reused free ellipsoid is the centred Löwner-John ellipsoid (step iv)
    from centroidal_lpg.cwc.ellipsoid import minimum_volume_ellipsoid
    rays = wrench_rays(contacts)
    plane = plane_basis(cone.direction)
    centred = minimum_volume_ellipsoid((rays / (cone.direction @ rays)).T @ plane, centred=True, eps=1e-10)
    shape_in_plane = plane.T @ cone.shape @ cone.shape @ plane * cone.outer_inflation ** 2
    np.testing.assert_allclose(shape_in_plane, centred.shape, rtol=1e-5, atol=1e-6 * np.abs(centred.shape).max())
    exact = ExactCwc(contacts)
    for wrench in cone.boundary(sphere_directions(80, 5, seed=2), cone.symmetric_alpha / cone.outer_inflation):
        assert exact.contains(wrench)


def semi_axes_in_wrench_space(cone):
    """Semi-axis lengths (ascending) of the outer section on ``d . z = 1`` and
    the axes as wrench directions (columns)."""
    plane = plane_basis(cone.direction)
    eigenvalues, axes = np.linalg.eigh(plane.T @ cone.shape.T @ cone.shape @ plane)
    return 1.0 / np.sqrt(eigenvalues[::-1]), cone.basis @ plane @ axes[:, ::-1]


def test_two_contact_cone_is_flat():
    """Paper Fig. 8: on both feet the yaw torque is limited by the soles' size
    (about mu x 0.1 m per newton of normal force), so the cone is flat along
    tau_z, 8 times thinner than along its widest axis; a gripper, far from the
    feet, thickens it."""
    # mu = 0.3, the friction these bounds were set with (TALOS's default is now 0.5)
    two = cone_of(talos_stance(2, friction=0.3).contacts)
    lengths, axes = semi_axes_in_wrench_space(two)
    assert lengths[0] / lengths[-1] < 0.15
    assert abs(axes[5, 0]) > 0.99  # the thin axis is the yaw torque
    assert lengths[0] < 0.15  # [N m / N]
    three_lengths, _ = semi_axes_in_wrench_space(cone_of(talos_stance(3, friction=0.3).contacts))
    assert three_lengths[0] > 1.2 * lengths[0]


@pytest.mark.parametrize("name", ["talos 3", "random 5", "two points"])
def test_independent_of_contact_order(built, name):
    contacts, cone, _ = built[name]
    rng = np.random.default_rng(13)
    for _ in range(3):
        order = rng.permutation(contacts.size)
        shuffled = make_contact_set(contacts.points_world[order], contacts.normals_world[order],
                                    contacts.mu[order], contacts.reference_point)
        other = cone_of(shuffled)
        np.testing.assert_allclose(other.direction_wrench, cone.direction_wrench, atol=1e-5)
        np.testing.assert_allclose(other.shape_wrench, cone.shape_wrench, atol=1e-4 * np.abs(cone.shape).max())
        np.testing.assert_allclose(other.basis @ other.basis.T, cone.basis @ cone.basis.T, atol=1e-9)


def test_two_point_contacts_lose_the_moment_about_their_line():
    contacts = two_points()
    cone = cone_of(contacts)
    p1, p2 = contacts.points_world
    line = (p2 - p1) / np.linalg.norm(p2 - p1)
    trivial = np.concatenate([np.cross(p1 - contacts.reference_point, line), line])
    np.testing.assert_allclose(cone.basis.T @ trivial, 0.0, atol=1e-12)
    inside = cone.boundary(sphere_directions(1, 4), 0.2)[0]
    assert cone.contains(inside)
    assert not cone.contains(inside + 1e-3 * np.linalg.norm(inside) * trivial / np.linalg.norm(trivial))
    assert not ExactCwc(contacts).contains(inside + 1e-3 * np.linalg.norm(inside) * trivial)


@pytest.mark.parametrize("reference, bound", [("contact", 2e-3), ("elsewhere", 3e-2)])
def test_one_point_contact_outer_cone_fits_its_friction_cone(reference, bound):
    """With torques about the contact point the wrench is (f, 0): the 4 rays'
    Löwner-John circle is the friction cone's circle (up to the 64-gon
    certification slack). About another point the span coordinates are a
    skewed image of f and the fit is only close."""
    base = one_point()
    point = base.points_world[0]
    contacts = make_contact_set(base.points_world, base.normals_world, base.mu,
                                point if reference == "contact" else base.reference_point)
    cone = cone_of(contacts)
    assert cone.rank == 3
    rotation = rotation_contact_to_world(contacts.normals_world[0])
    angles = np.linspace(0, 2 * np.pi, 37)
    forces = (rotation @ np.vstack([0.6 * np.cos(angles), 0.6 * np.sin(angles), np.ones_like(angles)])).T
    wrenches = forces @ wrench_map(contacts).T
    margins = cone.margin(wrenches, 1.0) / np.linalg.norm(wrenches, axis=1)
    assert np.abs(margins).max() < bound
    assert cone.contains(wrenches, 1.0).all()


def test_padded_form_and_margin_agree(built):
    _, cone, _ = built["two points"]
    B6, d6, Q6 = cone.padded()
    rng = np.random.default_rng(0)
    for wrench in rng.normal(size=(20, 6)):
        z6 = B6.T @ wrench
        assert cone.alpha * d6 @ z6 - np.linalg.norm(Q6 @ z6) == pytest.approx(cone.margin(wrench), abs=1e-12)
    # padded components of z6 do not change the wrench nor the margin
    z6 = rng.normal(size=6)
    z6_other = z6.copy()
    z6_other[cone.rank:] += 5.0
    np.testing.assert_allclose(B6 @ z6, B6 @ z6_other)


def test_casadi_margin_matches_margin_and_finite_differences(built):
    _, cone, _ = built["talos 3"]
    B6, d6, Q6 = cone.padded()
    z = ca.SX.sym("z", 6)
    eps = 1e-3
    margin = casadi_margin(z, B6, d6, Q6, cone.alpha, eps)
    evaluate = ca.Function("g", [z], [margin, ca.gradient(margin, z)])
    exact = ca.Function("g0", [z], [casadi_margin(z, B6, d6, Q6, cone.alpha, 0.0)])
    rng = np.random.default_rng(17)
    for z_value in rng.normal(size=(25, 6)):
        value, gradient = (np.array(v).ravel() for v in evaluate(z_value))
        reference = cone.margin(B6 @ z_value)
        assert float(exact(z_value)) == pytest.approx(reference, abs=1e-12)
        assert reference - eps <= value[0] <= reference + 1e-15
        step = 1e-6
        finite = np.array([(float(evaluate(z_value + step * e)[0]) - float(evaluate(z_value - step * e)[0]))
                           / (2 * step) for e in np.eye(6)])
        np.testing.assert_allclose(gradient, finite, atol=1e-6)
    with pytest.raises(ValueError):
        casadi_margin(z, np.eye(5), d6, Q6, cone.alpha, eps)


def test_tune_alpha_finds_a_larger_alpha_whose_boundary_is_inside(built):
    contacts, cone, exact = built["talos 2"]
    tuning = tune_alpha(cone, exact, iterations=5, samples=24)
    assert tuning.lower_inside
    assert cone.guaranteed_alpha <= tuning.alpha <= cone.symmetric_alpha
    assert tuning.alpha > 0.3  # the feet allow more than the paper's fixed 0.3
    check = cone.boundary(sphere_directions(24, 5, seed=0), tuning.alpha)
    assert all(exact.contains(w) for w in check)


def test_invalid_inputs_are_refused():
    with pytest.raises(ValueError):
        build_quadratic_cwc(np.zeros((2, 3)), np.zeros((2, 3)), 0.5)
    with pytest.raises(ValueError):
        build_quadratic_cwc(np.zeros((2, 3)), np.tile(UP, (2, 1)), -0.1)
    with pytest.raises(ValueError):
        build_quadratic_cwc(np.zeros((2, 3)), np.tile(UP, (3, 1)), 0.5)


def test_wrench_span_ranks():
    collinear = make_contact_set([[0, 0, 0], [1, 0, 0], [2, 0, 0]], np.tile(UP, (3, 1)), 0.5)
    assert wrench_span(wrench_rays(collinear)).shape[1] == 5
    assert wrench_span(wrench_rays(talos_stance(2).contacts)).shape[1] == 6


def test_ray_extent_is_where_the_margin_vanishes(built):
    rng = np.random.default_rng(6)
    for name in ("talos 3", "two points"):
        contacts, cone, exact = built[name]
        origin = cone.direction_wrench
        for _ in range(5):
            direction = cone.basis @ rng.normal(size=cone.rank)
            for alpha in (1.0, 0.3):
                extent = cone.ray_extent(origin, direction, alpha)
                if np.isinf(extent):
                    assert cone.contains(origin + 1e3 * direction, alpha)
                    continue
                assert cone.margin(origin + extent * direction, alpha) == pytest.approx(0.0, abs=1e-9)
                assert cone.contains(origin + 0.99 * extent * direction, alpha)
                assert not cone.contains(origin + 1.01 * extent * direction, alpha)
        direction = cone.basis @ rng.normal(size=cone.rank)
        extent = exact.ray_extent(origin, direction)
        assert exact.contains(origin + 0.99 * extent * direction)
        assert not exact.contains(origin + 1.02 * extent * direction)


def test_casadi_margin_is_reachable_from_the_class(built):
    _, cone, _ = built["talos 2"]
    z6 = np.arange(6.0)
    assert float(QuadraticCwc.casadi_margin(z6, *cone.padded(), 0.3, 0.0)) == \
        pytest.approx(cone.margin(cone.padded()[0] @ z6, 0.3))


def test_talos_stances_use_the_sole_geometry():
    sole = load_robot_config("talos").effectors["left_sole"]
    two = talos_stance(2)
    assert two.contacts.size == 8
    left = two.contacts.points_world[:4]
    assert np.ptp(left[:, 0]) == pytest.approx(2 * sole.half_length, abs=1e-3)
    assert np.ptp(left[:, 1]) == pytest.approx(2 * sole.half_width, abs=1e-3)
    np.testing.assert_allclose(two.contacts.normals_world, np.tile(UP, (8, 1)), atol=1e-2)
    four = talos_stance(4)
    assert four.contacts.size == 10
    np.testing.assert_allclose(four.contacts.reference_point, four.com_world)
    assert four.gravity_wrench[2] == pytest.approx(four.mass * 9.81)


def test_alpha_rows_order_the_scalings():
    from centroidal_lpg.cwc.analysis import alpha_rows, cross_section, polygon_area

    radius = np.full(360, 2.0)
    assert polygon_area(radius, 2 * np.pi * np.arange(360) / 360) == pytest.approx(np.pi * 4.0, rel=1e-3)
    stance = talos_stance(2)
    cone = cone_of(stance.contacts)
    exact = ExactCwc(stance.contacts)
    linear = linear_cwc(stance.contacts.points_world, stance.contacts.normals_world, stance.contacts.mu,
                        stance.contacts.reference_point)
    alphas = (1.0, 0.5, 0.2)
    section = cross_section(cone, exact, linear, stance.gravity_wrench, alphas, directions=24)
    # the linear section is inside the exact one, which is inside the outer one
    assert (section.linear <= section.exact * (1 + 1e-6)).all()
    assert (section.exact <= section.quadratic[1.0] * (1 + 1e-6)).all()
    rows = alpha_rows(cone, exact, section, alphas, boundary_samples=20, volume_samples=100, seed=0)
    assert [row.alpha for row in rows] == list(alphas)
    assert rows[0].inside_fraction == 0.0 and rows[-1].inside_fraction == 1.0
    assert rows[0].volume_ratio > 1.0 > rows[1].volume_ratio > rows[2].volume_ratio
    assert rows[-1].section_inside_fraction == 1.0


def test_cones_containing_a_line_are_refused():
    """Two opposite hands with much friction can squeeze without limit: the
    cone contains a line, QP (18) has no solution."""
    with pytest.raises(SolverError) as error:
        build_quadratic_cwc([[0.0, 0.5, 1.0], [0.0, -0.5, 1.0]], [[0.0, -1.0, 0.0], [0.0, 1.0, 0.0]], 1.2)
    assert error.value.status == "not_pointed"


def test_seeded_random_sets_either_build_a_valid_cone_or_raise():
    rng = np.random.default_rng(123)
    built_count = 0
    for _ in range(40):
        count = int(rng.integers(1, 12))
        contacts = make_contact_set(rng.uniform(-1, 1, size=(count, 3)),
                                    UP + rng.uniform(0, 1.2) * rng.normal(size=(count, 3)),
                                    rng.uniform(0.1, 1.2, count), rng.uniform(-1, 1, 3))
        try:
            cone = cone_of(contacts)
        except SolverError as error:
            assert error.status in ("not_pointed", "not_bounded")
            continue
        built_count += 1
        assert cone.centre_offset <= 1e-3
        assert cone.contains(wrench_rays(contacts).T, alpha=1.0, tol=1e-7).all()
        assert cone.contains(wrench_rays(contacts, 64, circumscribed=True).T, alpha=1.0, tol=1e-7).all()
    assert built_count >= 25


def test_tune_alpha_with_the_dual_newton_certifies_what_the_socps_accept(built):
    from centroidal_lpg.cwc.dual_newton import PaddedNewton, newton_distribution_function

    contacts, cone, exact = built["talos 2"]
    newton = PaddedNewton(newton_distribution_function(contacts.size), contacts.size)
    plain = tune_alpha(cone, exact, iterations=5, samples=24)
    fast = tune_alpha(cone, exact, iterations=5, samples=24, newton=newton)
    assert fast.socp_solves < plain.socp_solves
    # a Newton certificate never rejects: the tuned alpha is at least the SOCPs' one
    assert fast.alpha >= plain.alpha
    check = cone.boundary(sphere_directions(24, 5, seed=0), fast.alpha)
    assert all(exact.contains(w) for w in check)
