"""Gaussian mixtures: EM recovery, numpy/CasADi evaluation, gradients."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy.stats import multivariate_normal

from proxy_learning import GaussianMixture, fit_gmm
from proxy_learning.gmm import InvalidMixtureError


def random_mixture(rng: np.random.Generator, n_components: int = 4) -> GaussianMixture:
    weights = rng.uniform(0.5, 1.5, n_components)
    means = rng.normal(0.0, 0.3, (n_components, 3)) + [0.0, 0.0, 0.8]
    covariances = []
    for _ in range(n_components):
        a = rng.normal(0.0, 0.1, (3, 3))
        covariances.append(a @ a.T + 0.002 * np.eye(3))
    return GaussianMixture(weights / weights.sum(), means, np.array(covariances))


def test_em_recovers_known_three_component_mixture():
    rng = np.random.default_rng(0)
    truth = GaussianMixture(np.array([0.5, 0.3, 0.2]),
                            np.array([[0.0, 0.0, 0.8], [0.4, 0.1, 0.6], [-0.3, -0.2, 0.9]]),
                            np.array([np.diag([0.010, 0.004, 0.006]), np.diag([0.003, 0.008, 0.002]),
                                      np.diag([0.005, 0.002, 0.009])]))
    data = truth.sample(20000, rng)
    fitted = fit_gmm(data, 3, np.random.default_rng(1)).mixture
    # match components by nearest mean
    order = [int(np.argmin(np.linalg.norm(fitted.means - m, axis=1))) for m in truth.means]
    assert sorted(order) == [0, 1, 2]
    np.testing.assert_allclose(fitted.means[order], truth.means, atol=0.01)
    np.testing.assert_allclose(fitted.weights[order], truth.weights, atol=0.02)
    np.testing.assert_allclose(fitted.covariances[order], truth.covariances, atol=0.0015)


def test_em_likelihood_not_worse_than_truth_on_its_samples():
    rng = np.random.default_rng(3)
    truth = random_mixture(rng, 3)
    data = truth.sample(5000, rng)
    result = fit_gmm(data, 3, np.random.default_rng(4))
    assert result.converged
    assert result.mean_log_likelihood >= truth.logpdf(data).mean() - 1e-3


def test_logpdf_matches_scipy_sum_of_components():
    rng = np.random.default_rng(1)
    gmm = random_mixture(rng)
    x = rng.normal(0.0, 0.5, (200, 3)) + [0, 0, 0.8]
    expected = np.log(sum(w * multivariate_normal(m, c).pdf(x)
                          for w, m, c in zip(gmm.weights, gmm.means, gmm.covariances)))
    np.testing.assert_allclose(gmm.logpdf(x), expected, rtol=1e-10, atol=1e-10)
    assert gmm.logpdf(x.reshape(10, 20, 3)).shape == (10, 20)


def test_logpdf_is_finite_where_density_underflows():
    gmm = random_mixture(np.random.default_rng(2))
    far = np.array([[30.0, -40.0, 50.0]])
    value = gmm.logpdf(far)[0]
    assert np.isfinite(value) and value < -1e4
    single = max(np.log(w) + multivariate_normal(m, c).logpdf(far[0])
                 for w, m, c in zip(gmm.weights, gmm.means, gmm.covariances))
    assert value == pytest.approx(single, rel=1e-9)  # dominated by one component


@pytest.mark.parametrize("symbol", [ca.SX, ca.MX])
def test_casadi_logpdf_and_gradient_match_numpy_and_finite_differences(symbol):
    rng = np.random.default_rng(5)
    gmm = random_mixture(rng, 5)
    x = symbol.sym("x", 3)
    expression = gmm.casadi_logpdf(x)
    function = ca.Function("logp", [x], [expression, ca.gradient(expression, x)])
    for point in rng.normal(0.0, 0.4, (30, 3)) + [0, 0, 0.8]:
        value, gradient = function(point)
        assert float(value) == pytest.approx(gmm.logpdf(point), rel=1e-10, abs=1e-10)
        step = 1e-6
        fd = np.array([(gmm.logpdf(point + step * e) - gmm.logpdf(point - step * e)) / (2 * step)
                       for e in np.eye(3)])
        np.testing.assert_allclose(np.array(gradient).ravel(), fd, rtol=1e-5, atol=1e-5)


def test_casadi_logpdf_finite_far_away():
    gmm = random_mixture(np.random.default_rng(6))
    x = ca.SX.sym("x", 3)
    function = ca.Function("logp", [x], [gmm.casadi_logpdf(x), ca.gradient(gmm.casadi_logpdf(x), x)])
    value, gradient = function([30.0, -40.0, 50.0])
    assert float(value) == pytest.approx(gmm.logpdf(np.array([30.0, -40.0, 50.0])), rel=1e-12)
    assert np.all(np.isfinite(np.array(gradient)))


def test_marginal_matches_numerical_integration():
    gmm = random_mixture(np.random.default_rng(7), 3)
    marginal = gmm.marginal((0, 2))
    point = np.array([0.05, 0.85])
    y = np.linspace(-3.0, 3.0, 4001)
    grid = np.column_stack([np.full_like(y, point[0]), y, np.full_like(y, point[1])])
    integral = np.trapezoid(np.exp(gmm.logpdf(grid)), y)
    assert np.exp(marginal.logpdf(point)) == pytest.approx(integral, rel=1e-6)


def test_invalid_parameters_raise_with_component():
    with pytest.raises(InvalidMixtureError) as error:
        GaussianMixture(np.array([0.5, 0.5]), np.zeros((2, 3)), np.array([np.eye(3), -np.eye(3)]))
    assert error.value.component == 1
    with pytest.raises(InvalidMixtureError):
        GaussianMixture(np.array([0.7, 0.7]), np.zeros((2, 3)), np.array([np.eye(3)] * 2))


def test_mode_is_the_highest_point_of_a_grid():
    """Mean shift from every component mean finds the global maximum of an
    overlapping two-component mixture (not the heavier component's mean)."""
    gmm = GaussianMixture(np.array([0.6, 0.4]), np.array([[0.0, 0.0], [0.3, 0.1]]),
                          np.array([[[0.04, 0.0], [0.0, 0.04]], [[0.002, 0.0], [0.0, 0.002]]]))
    axes = np.arange(-0.5, 0.8, 1e-3)
    grid = np.stack(np.meshgrid(axes, axes, indexing="ij"), axis=-1)
    values = gmm.logpdf(grid)
    expected = grid[np.unravel_index(np.argmax(values), values.shape)]
    np.testing.assert_allclose(gmm.mode(), expected, atol=1e-3)
    assert np.linalg.norm(gmm.mode() - gmm.means[1]) < 0.05  # the narrow component's peak wins
    np.testing.assert_allclose(gmm.mean(), [0.12, 0.04])
