"""KL divergence estimator, KDE and size selection."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import multivariate_normal

from proxy_learning import GaussianMixture, IsotropicKde
from proxy_learning.divergence import kl_gaussians, kl_monte_carlo, select_size
from proxy_learning.kde import silverman_bandwidth


def test_monte_carlo_kl_matches_closed_form_between_gaussians():
    rng = np.random.default_rng(0)
    mean_p, mean_q = np.array([0.0, 0.1, 0.8]), np.array([0.05, -0.05, 0.7])
    cov_p = np.array([[0.02, 0.005, 0.0], [0.005, 0.01, 0.002], [0.0, 0.002, 0.015]])
    cov_q = np.diag([0.03, 0.02, 0.01])
    p, q = multivariate_normal(mean_p, cov_p), multivariate_normal(mean_q, cov_q)
    estimate = kl_monte_carlo(lambda n, r: p.rvs(n, random_state=r), p.logpdf, q.logpdf, 200000, rng)
    exact = kl_gaussians(mean_p, cov_p, mean_q, cov_q)
    assert exact > 0.3
    assert abs(estimate.value - exact) < 4 * estimate.stderr
    assert estimate.stderr < 0.01 * exact


def test_closed_form_kl_is_zero_for_identical_and_asymmetric():
    mean, cov = np.zeros(3), np.diag([1.0, 2.0, 3.0])
    assert kl_gaussians(mean, cov, mean, cov) == pytest.approx(0.0, abs=1e-12)
    other = np.diag([2.0, 1.0, 1.0])
    assert kl_gaussians(mean, cov, mean, other) != pytest.approx(kl_gaussians(mean, other, mean, cov))


def test_kde_is_a_normalised_mixture_of_isotropic_kernels():
    rng = np.random.default_rng(1)
    points = rng.normal(0.0, 0.2, (50, 3))
    kde = IsotropicKde(points, 0.05)
    as_gmm = GaussianMixture(np.full(50, 1 / 50), points, np.array([0.05 ** 2 * np.eye(3)] * 50))
    x = rng.normal(0.0, 0.3, (100, 3))
    np.testing.assert_allclose(kde.logpdf(x, chunk=7), as_gmm.logpdf(x), rtol=1e-10)
    # marginal of the KDE is the KDE of the projected points
    np.testing.assert_allclose(kde.marginal((0, 2)).logpdf(x[:, [0, 2]]),
                               as_gmm.marginal((0, 2)).logpdf(x[:, [0, 2]]), rtol=1e-10)


def test_silverman_bandwidth_shrinks_with_sample_count():
    rng = np.random.default_rng(2)
    small, large = rng.normal(0, 0.1, (1000, 3)), rng.normal(0, 0.1, (128000, 3))
    ratio = silverman_bandwidth(small) / silverman_bandwidth(large)
    assert ratio == pytest.approx(128 ** (1 / 7), rel=0.02)
    assert silverman_bandwidth(small) == pytest.approx(0.1 * (4 / 5) ** (1 / 7) * 1000 ** (-1 / 7), rel=0.05)


def test_select_size_stops_where_divergence_stops_improving():
    sizes = list(range(1, 11))
    plateau = [1.0, 0.5, 0.3, 0.2, 0.17, 0.12, 0.118, 0.117, 0.117, 0.116]
    assert select_size(sizes, plateau, [0.001] * 10) == 6  # 0.12 is within 5 % of the 0.884 gain, 0.17 is not
    rising = [1.0, 0.6, 0.4, 0.3, 0.35, 0.4, 0.5, 0.6, 0.7, 0.8]
    assert select_size(sizes, rising, [0.001] * 10) == 4  # over-fitting after the minimum
    noisy = [1.0, 0.5, 0.31, 0.3, 0.29, 0.3, 0.3, 0.3, 0.3, 0.3]
    assert select_size(sizes, noisy, [0.02] * 10) == 3  # gains below 2 stderr are noise
