"""Dual semismooth Newton for minimum-norm force distributions: the cone
projection (Moreau decomposition, its written-out Jacobian against finite
differences) and the optimum against Clarabel's SOCP, evaluated by CasADi's
virtual machine (the compiled form is checked through the OCP in
test_ocp_derivatives.py)."""

import casadi as ca
import numpy as np
import pytest

from centroidal_lpg.cwc import ExactCwc
from centroidal_lpg.cwc.dual_newton import (RESIDUAL_TOLERANCE, PaddedNewton, newton_distribution_function,
                                            project_on_cone, projection_jacobian)
from centroidal_lpg.cwc.examples import loaded_unit_wrenches, talos_stance, two_point_contacts

_vector, _normal, _mu = ca.SX.sym("v", 3), ca.SX.sym("n", 3), ca.SX.sym("mu")
PROJECT = ca.Function("project", [_vector, _normal, _mu],
                      [project_on_cone(_vector, _normal, _mu), projection_jacobian(_vector, _normal, _mu)])


def random_cone(rng: np.random.Generator) -> tuple[np.ndarray, float]:
    normal = rng.normal(size=3)
    return normal / np.linalg.norm(normal), float(rng.uniform(0.2, 1.5))


def in_cone(vector: np.ndarray, normal: np.ndarray, mu: float, slack: float) -> bool:
    normal_part = vector @ normal
    return bool(np.linalg.norm(vector - normal_part * normal) <= mu * normal_part + slack)


def test_projection_is_the_moreau_decomposition():
    """Pi(v) is in K, v - Pi(v) in the polar cone and orthogonal to Pi(v), and
    projecting twice changes nothing; all three pieces are drawn."""
    rng = np.random.default_rng(0)
    pieces = {"inside": 0, "polar": 0, "boundary": 0}
    for _ in range(300):
        normal, mu = random_cone(rng)
        vector = rng.normal(size=3)
        projection = np.asarray(PROJECT(vector, normal, mu)[0]).ravel()
        rest = vector - projection
        assert in_cone(projection, normal, mu, 1e-12)
        assert in_cone(-rest, normal, 1.0 / mu, 1e-12)  # the polar cone of K_mu is -K_(1/mu)
        assert abs(rest @ projection) <= 1e-12
        np.testing.assert_allclose(np.asarray(PROJECT(projection, normal, mu)[0]).ravel(), projection, atol=1e-12)
        piece = ("inside" if in_cone(vector, normal, mu, 0.0) else
                 "polar" if in_cone(-vector, normal, 1.0 / mu, 0.0) else "boundary")
        pieces[piece] += 1
    assert min(pieces.values()) >= 30


def test_projection_jacobian_matches_finite_differences():
    rng = np.random.default_rng(1)
    step = 1e-6
    checked = 0
    for _ in range(200):
        normal, mu = random_cone(rng)
        vector = rng.normal(size=3)
        jacobian = np.asarray(PROJECT(vector, normal, mu)[1])
        numeric = np.column_stack([
            (np.asarray(PROJECT(vector + step * e, normal, mu)[0]) - np.asarray(PROJECT(vector - step * e, normal, mu)[0])
             ).ravel() / (2 * step) for e in np.eye(3)])
        if np.abs(numeric - jacobian).max() > 1e-5:
            # only on a border between two pieces, where the projection is not differentiable
            assert any(abs(np.linalg.norm(vector - (vector @ normal) * normal) - bound) < 1e-5
                       for bound in (mu * (vector @ normal), -(vector @ normal) / mu))
        else:
            checked += 1
    assert checked >= 190


@pytest.mark.parametrize("contacts", [
    talos_stance(2).contacts,
    talos_stance(4).contacts,  # grippers on a wall: non-coplanar normals
    two_point_contacts(),  # a 5D span, where G dPi G^T can be singular on it once both cones are active
], ids=["feet", "feet_and_grippers", "two_points"])
def test_newton_forces_are_the_socp_optimum(contacts):
    """On seeded random wrenches, inside (random forces in the cones, with
    contacts left unloaded so that cones are active) and outside (pulling),
    the Newton solve converges exactly where the SOCP finds a distribution,
    to the same forces (at least as small)."""
    exact = ExactCwc(contacts)
    inside = loaded_unit_wrenches(contacts, np.random.default_rng(2), 60)
    wrenches = np.vstack([inside, -inside[:10]])
    forces, residuals = PaddedNewton(newton_distribution_function(contacts.size), contacts.size)(
        exact._reduced_wrench_map, contacts.normals_world, contacts.mu, exact._to_reduced(wrenches))
    active_cones = feasible = 0
    for wrench, force, residual in zip(wrenches, forces, residuals):
        reference = exact.distribution(wrench)
        assert (residual <= RESIDUAL_TOLERANCE) == (reference is not None)
        if reference is None:
            continue
        feasible += 1
        # Clarabel stops at 1e-9 gaps, a few 1e-6 off in the forces; Newton's
        # f = Pi(G^T lambda) with G f = w is the KKT point itself: never worse
        np.testing.assert_allclose(force, reference.forces_world, atol=1e-5)
        assert np.sum(force**2) <= np.sum(reference.forces_world**2) + 1e-9
        np.testing.assert_allclose(exact.wrench_map @ force.ravel(), wrench, atol=1e-10)
        assert exact._cone_violation(force.ravel()) <= 1e-14
        active_cones += exact._cone_violation(exact._least_norm @ wrench) > 1e-9
    assert feasible >= 50 and active_cones >= 10


def test_distribute_with_newton_matches_the_socps():
    """``ExactCwc.distribute(newton=...)`` gives what the SOCP path gives:
    the same NaNs (pulling wrenches), the same forces to Clarabel's accuracy."""
    contacts = talos_stance(2).contacts
    exact = ExactCwc(contacts)
    rng = np.random.default_rng(4)
    standing = talos_stance(2).gravity_wrench
    wrenches = standing + rng.normal(size=(40, 6)) * [60, 60, 200, 40, 40, 10]
    wrenches[-5:] *= -1
    newton = PaddedNewton(newton_distribution_function(contacts.size + 2), contacts.size + 2)  # two spare
    with_newton = exact.distribute(wrenches, newton=newton)
    reference = ExactCwc(contacts).distribute(wrenches)
    np.testing.assert_array_equal(np.isnan(with_newton), np.isnan(reference))
    finite = np.isfinite(reference)
    assert finite.all(axis=(1, 2)).sum() >= 20
    np.testing.assert_allclose(with_newton[finite], reference[finite], atol=1e-5 * np.linalg.norm(standing))
