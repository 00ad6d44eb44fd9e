"""Figure helpers: level-set thresholds and the Fig. 11 plot."""

from __future__ import annotations

import numpy as np
import pytest

from centroidal_lpg.contacts import rotation_from_rpy
from proxy_learning import GaussianMixture
from proxy_learning.figures import compare_with_ground_truth, hpd_thresholds, plot_com_in_foot_frame
from proxy_learning.proxy import KinematicProxy


@pytest.mark.parametrize("mass", [0.25, 0.5, 0.9])
def test_hpd_threshold_of_a_gaussian_is_its_mahalanobis_ellipse(mass):
    axis = np.linspace(-6.0, 6.0, 601)
    x, y = np.meshgrid(axis, axis, indexing="ij")
    density = np.exp(-0.5 * (x ** 2 + y ** 2))
    threshold = hpd_thresholds(density, (mass,))[0]
    # the α region of a standard 2D normal is r² ≤ −2 ln(1 − α)
    assert -2.0 * np.log(threshold) == pytest.approx(-2.0 * np.log(1.0 - mass), rel=0.02)
    assert hpd_thresholds(density).tolist() == sorted(hpd_thresholds(density).tolist())


def test_comparison_with_a_ground_truth_drawn_from_the_proxy_itself():
    rng = np.random.default_rng(0)
    gmm = GaussianMixture(np.array([1.0]), np.array([[0.0, 0.0, 0.8]]), np.array([np.diag([0.01, 0.005, 0.004])]))
    proxy = KinematicProxy("test", {"foot": gmm}, {"foot": "foot"})
    placement = np.eye(4)
    placement[:3, :3] = rotation_from_rpy(0.0, 0.0, 0.5)
    placement[:3, 3] = [0.3, -0.2, 0.1]
    com_world = gmm.sample(1000, rng) @ placement[:3, :3].T + placement[:3, 3]
    metrics = compare_with_ground_truth(proxy, {"foot": placement}, com_world, "product", resolution=0.03)["metrics"]
    assert metrics["mean_offset_m"] < 0.01
    assert metrics["truth_share_in_approx_90"] == pytest.approx(0.9, abs=0.03)
    # volume of the 90 % ellipsoid: 4/3 π r³ sqrt(det Σ), r² = χ²_3(0.9) = 6.251
    exact = 4.0 / 3.0 * np.pi * 6.251 ** 1.5 * np.sqrt(0.01 * 0.005 * 0.004)
    assert metrics["volume_90_approx_m3"] == pytest.approx(exact, rel=0.05)


def test_plot_com_in_foot_frame_writes_png(tmp_path):
    gmm = GaussianMixture(np.array([0.5, 0.5]), np.array([[0.0, 0.0, 0.8], [0.1, 0.0, 0.7]]),
                          np.array([np.eye(3) * 0.01, np.eye(3) * 0.02]))
    t = np.linspace(0.0, 1.0, 50)
    with_term = np.column_stack([0.3 * t, 0.05 * np.sin(6 * t), 0.8 + 0.1 * t])
    without_term = with_term + [0.0, 0.0, -0.1]
    foot = np.eye(4)
    foot[:3, 3] = [0.1, -0.1, 0.0]
    path = plot_com_in_foot_frame(with_term, without_term, foot, gmm, tmp_path / "fig11.png")
    assert path.stat().st_size > 10000
    moving = np.repeat(foot[None], 50, axis=0)
    assert plot_com_in_foot_frame(with_term, without_term, moving, gmm, tmp_path / "b.png").is_file()
