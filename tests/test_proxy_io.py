"""KinematicProxy: YAML round trip, committed proxies, numpy vs CasADi."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from centroidal_lpg.contacts import rotation_from_rpy
from centroidal_lpg.exceptions import ConfigError
from centroidal_lpg.robot import load_robot_config
from proxy_learning import GaussianMixture, KinematicProxy


def small_proxy(rng: np.random.Generator) -> KinematicProxy:
    effectors = {}
    for name, height in (("left_sole", 0.8), ("right_sole", 0.8), ("right_gripper", 0.0)):
        means = rng.normal(0.0, 0.05, (2, 3)) + [0.0, 0.0, height]
        covariances = np.array([np.diag(rng.uniform(0.005, 0.02, 3)) for _ in range(2)])
        effectors[name] = GaussianMixture(np.array([0.4, 0.6]), means, covariances)
    return KinematicProxy("talos", effectors, {n: f"{n}_frame" for n in effectors},
                          {"seed": 3, "samples_per_effector": 10, "effectors": {"left_sole": {"chosen_size": 2}}})


def transform(rng: np.random.Generator, offset) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = rotation_from_rpy(*rng.uniform(-0.3, 0.3, 3))
    out[:3, 3] = np.asarray(offset) + rng.normal(0.0, 0.05, 3)
    return out


def test_saved_proxy_round_trips_exactly(tmp_path):
    proxy = small_proxy(np.random.default_rng(0))
    loaded = KinematicProxy.load(proxy.save(tmp_path / "p.yaml"))
    assert loaded.robot == proxy.robot and loaded.frames == proxy.frames
    assert loaded.metadata["seed"] == 3
    assert loaded.metadata["effectors"]["left_sole"]["chosen_size"] == 2
    for name, gmm in proxy.effectors.items():
        np.testing.assert_array_equal(loaded.effectors[name].weights, gmm.weights)
        np.testing.assert_array_equal(loaded.effectors[name].means, gmm.means)
        np.testing.assert_array_equal(loaded.effectors[name].covariances, gmm.covariances)
    again = KinematicProxy.load(loaded.save(tmp_path / "q.yaml"))
    assert (tmp_path / "p.yaml").read_text() == (tmp_path / "q.yaml").read_text()
    assert again.metadata == loaded.metadata


def test_load_errors_name_the_file_and_key(tmp_path):
    with pytest.raises(ConfigError):
        KinematicProxy.load(tmp_path / "missing.yaml")
    (tmp_path / "bad.yaml").write_text("robot: talos\neffectors:\n  left_sole: {frame: x}\n")
    with pytest.raises(ConfigError) as error:
        KinematicProxy.load(tmp_path / "bad.yaml")
    assert error.value.key == "effectors.left_sole"


@pytest.mark.parametrize("robot", ["talos", "solo12"])
def test_committed_proxy_covers_every_effector_and_puts_com_above_the_feet(robot):
    proxy = KinematicProxy.load(robot)
    config = load_robot_config(robot)
    assert set(proxy.effectors) == set(config.effectors)
    assert proxy.frames == {name: e.frame for name, e in config.effectors.items()}
    assert proxy.metadata["samples_per_effector"] >= 1000
    for name, gmm in proxy.effectors.items():
        curve = proxy.metadata["effectors"][name]["kl_curve"]
        assert gmm.n_components == proxy.metadata["effectors"][name]["chosen_size"]
        assert len(curve["kl"]) == len(curve["sizes"]) and min(curve["kl"]) > 0
        mean = gmm.weights @ gmm.means
        if config.effectors[name].kind == "planar":
            assert 0.6 < mean[2] < 1.0  # CoM height above a TALOS sole (paper Fig. 2)
        elif robot == "solo12":
            assert mean[2] > 0.0  # CoM above the supporting foot


def test_product_and_min_modes():
    rng = np.random.default_rng(1)
    proxy = small_proxy(rng)
    contacts = [("left_sole", transform(rng, [0, 0.1, 0])), ("right_sole", transform(rng, [0, -0.1, 0]))]
    com = np.array([0.02, 0.0, 0.78])
    singles = [proxy.log_likelihood(com, [c]) for c in contacts]
    assert proxy.log_likelihood(com, contacts, "product") == pytest.approx(sum(singles))
    assert proxy.log_likelihood(com, contacts, "min") == pytest.approx(min(singles))
    batch = np.stack([com, com + 0.1])
    assert proxy.log_likelihood(batch, contacts).shape == (2,)
    # the density lives in the contact frame: moving contact and CoM together changes nothing
    shift = np.eye(4)
    shift[:3, :3] = rotation_from_rpy(0.0, 0.0, 0.7)
    shift[:3, 3] = [1.0, -2.0, 0.3]
    moved = [(name, shift @ t) for name, t in contacts]
    moved_com = shift[:3, :3] @ com + shift[:3, 3]
    assert proxy.log_likelihood(moved_com, moved) == pytest.approx(proxy.log_likelihood(com, contacts))
    with pytest.raises(ValueError):
        proxy.log_likelihood(com, contacts, "mean")
    assert proxy.log_likelihood(com, []) == 0.0


@pytest.mark.parametrize("mode", ["product", "min"])
def test_casadi_log_likelihood_matches_numpy_with_parameters(mode):
    rng = np.random.default_rng(2)
    proxy = small_proxy(rng)
    names = ["left_sole", "right_sole", "right_gripper"]
    com = ca.SX.sym("c", 3)
    rotations = [ca.SX.sym(f"R{i}", 3, 3) for i in range(3)]
    positions = [ca.SX.sym(f"p{i}", 3) for i in range(3)]
    actives = [ca.SX.sym(f"a{i}") for i in range(3)]
    expression = proxy.casadi_log_likelihood(com, list(zip(names, rotations, positions, actives)), mode)
    function = ca.Function("logp", [com, *rotations, *positions, *actives],
                           [expression, ca.gradient(expression, com)])
    for trial in range(20):
        transforms = [transform(rng, [0, 0.1, 0]), transform(rng, [0, -0.1, 0]), transform(rng, [0.3, -0.4, 0.9])]
        active = rng.integers(0, 2, 3)
        point = rng.normal(0.0, 0.1, 3) + [0, 0, 0.8]
        value, gradient = function(point, *[t[:3, :3] for t in transforms], *[t[:3, 3] for t in transforms],
                                   *active.astype(float))
        contacts = [(n, t) for n, t, a in zip(names, transforms, active) if a]
        assert float(value) == pytest.approx(float(proxy.log_likelihood(point, contacts, mode)), rel=1e-10, abs=1e-10)
        step = 1e-6
        fd = [(proxy.log_likelihood(point + step * e, contacts, mode)
               - proxy.log_likelihood(point - step * e, contacts, mode)) / (2 * step) for e in np.eye(3)]
        np.testing.assert_allclose(np.array(gradient).ravel(), fd, rtol=1e-5, atol=1e-5)


def test_casadi_log_likelihood_accepts_numpy_placements_and_mx():
    rng = np.random.default_rng(4)
    proxy = small_proxy(rng)
    placement = transform(rng, [0, 0.1, 0])
    com = ca.MX.sym("c", 3)
    expression = proxy.casadi_log_likelihood(com, [("left_sole", placement[:3, :3], placement[:3, 3], 1.0)])
    point = np.array([0.0, 0.05, 0.8])
    assert float(ca.Function("f", [com], [expression])(point)) == pytest.approx(
        float(proxy.log_likelihood(point, [("left_sole", placement)])), rel=1e-10)
