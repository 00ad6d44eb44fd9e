"""The committed TALOS proxy peaks over the foot, not behind it (issue 19).

The densities are read from config/proxies/talos.yaml with yaml and evaluated
with plain numpy (no proxy_learning code), on grids.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import yaml

from centroidal_lpg.robot import CONFIG_DIR, load_robot

SOLES = ("left_sole", "right_sole")


def stored_mixture(effector: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Weights (K,), means (K, 3) [m], covariances (K, 3, 3) [m²] and the KDE bandwidth [m] as stored."""
    data = yaml.safe_load((CONFIG_DIR / "proxies" / "talos.yaml").read_text())
    entry = data["effectors"][effector]
    mixture = entry["mixture"]
    return (np.array(mixture["weights"]), np.array(mixture["means"]), np.array(mixture["covariances"]),
            float(entry["kde_bandwidth_m"]))


def density(points: np.ndarray, weights: np.ndarray, means: np.ndarray, covariances: np.ndarray) -> np.ndarray:
    """Σ_k w_k N(x | μ_k, Σ_k) at points (..., D), textbook formula."""
    dim = means.shape[1]
    total = np.zeros(points.shape[:-1])
    for w, mu, sigma in zip(weights, means, covariances):
        d = points - mu
        quadratic = np.einsum("...i,ij,...j->...", d, np.linalg.inv(sigma), d)
        total += w * np.exp(-0.5 * quadratic) / np.sqrt((2 * np.pi) ** dim * np.linalg.det(sigma))
    return total


def reference_com_x_in_sole(effector: str) -> float:
    """x of the CoM in the sole frame at the reference (half-sitting) posture [m]."""
    robot = load_robot("talos")
    data = robot.model.createData()
    com = pin.centerOfMass(robot.model, data, robot.q_reference)
    pin.framesForwardKinematics(robot.model, data, robot.q_reference)
    placement = data.oMf[robot.model.getFrameId(robot.config.effectors[effector].frame)]
    return float((placement.rotation.T @ (com - placement.translation))[0])


@pytest.mark.parametrize("effector", SOLES)
def test_sole_density_peaks_over_the_foot_in_x(effector):
    """Two modes, two tolerances.

    * The x-marginal mode (where the density of the CoM's forward offset
      peaks) lies within one KDE bandwidth (≈ 4 cm, stored with the proxy) of
      the half-sitting CoM (x = +0.6 cm): the bandwidth is the resolution of
      the density the mixture was fitted to, no mode is located more finely.
      The uniform-joint proxy had it 16 cm behind the foot.
    * The 3D mode (where a single stance foot's -log p pulls the CoM) lies
      over the sole: |x| within the sole's half-length (0.10 m), i.e. a
      statically balanced CoM on that foot. The mixture's components are
      broad and overlap, so the 3D maximum moves by a few cm between fits
      (EM's local optima); the uniform-joint proxy had it 45 cm behind.
    """
    weights, means, covariances, bandwidth = stored_mixture(effector)
    xs = np.arange(-0.8, 0.8, 1e-3)
    x_marginal = density(xs[:, None], weights, means[:, :1], covariances[:, :1, :1])
    x_mode = xs[np.argmax(x_marginal)]
    assert abs(x_mode - reference_com_x_in_sole(effector)) <= bandwidth, x_mode

    axes = [np.arange(-0.8, 0.8, 0.01), np.arange(-0.8, 0.8, 0.01), np.arange(0.2, 1.3, 0.01)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
    values = density(grid, weights, means, covariances)
    mode = grid[np.unravel_index(np.argmax(values), values.shape)]
    half_length = load_robot("talos").config.effectors[effector].half_length
    assert abs(mode[0]) <= half_length, mode
    # and at the height of a standing robot, not a squat (half-sitting: 0.88 m)
    assert mode[2] > 0.75, mode
