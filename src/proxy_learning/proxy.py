"""The kinematic feasibility proxy: one CoM density per effector, combined
over the effectors in contact (paper eq. 12-13, and the min of Fig. 6)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np
import yaml

from centroidal_lpg.exceptions import ConfigError
from centroidal_lpg.robot import CONFIG_DIR

from .gmm import GaussianMixture, InvalidMixtureError

PROXY_DIR = CONFIG_DIR / "proxies"
"""Where ``KinematicProxy.load(<robot>)`` looks."""

MODES = ("product", "min")
"""``product``: Σ log p_i (independence, eq. 12); ``min``: min_i log p_i (Fig. 6)."""

_INACTIVE_LOG_DENSITY = 1e10
"""Stands in for an inactive contact in the CasADi min: larger than any log p."""


@dataclass(frozen=True)
class KinematicProxy:
    """CoM densities p_i(c_i) of a robot, c_i the CoM in effector i's contact frame.

    For a planar effector (a sole) the contact frame is the effector frame;
    for a point effector its origin is the effector and its axes are the
    contact surface's (z along the normal, x along the robot's heading), so
    the placements passed to the log-likelihoods are the contact placements
    of the plan.

    Attributes:
        robot: Robot name.
        effectors: Density per effector name.
        frames: Pinocchio frame per effector name.
        metadata: Everything else the file holds (sample counts, seed, KL
            curves, rules, library versions).
    """

    robot: str
    effectors: dict[str, GaussianMixture]
    frames: dict[str, str]
    metadata: dict = field(default_factory=dict, compare=False)

    @classmethod
    def load(cls, robot_or_path: str | Path) -> KinematicProxy:
        """Read ``config/proxies/<robot>.yaml``, or a YAML file by path.

        Raises:
            ConfigError: Missing file or key, or an invalid mixture.
        """
        path = Path(robot_or_path)
        if path.suffix not in (".yaml", ".yml"):
            path = PROXY_DIR / f"{robot_or_path}.yaml"
        if not path.is_file():
            raise ConfigError(str(path), "proxy", "no such proxy file (run: python -m proxy_learning learn)")
        data = yaml.safe_load(path.read_text())
        for key in ("robot", "effectors"):
            if key not in data:
                raise ConfigError(str(path), key, "missing")
        effectors, frames = {}, {}
        for name, entry in data["effectors"].items():
            try:
                effectors[name] = GaussianMixture.from_dict(entry["mixture"])
            except KeyError as error:
                raise ConfigError(str(path), f"effectors.{name}", f"missing {error}") from None
            except InvalidMixtureError as error:
                raise ConfigError(str(path), f"effectors.{name}.mixture", str(error)) from None
            frames[name] = str(entry.get("frame", ""))
        metadata = {key: value for key, value in data.items() if key not in ("robot", "effectors")}
        metadata["effectors"] = {name: {k: v for k, v in entry.items() if k != "mixture"}
                                 for name, entry in data["effectors"].items()}
        return cls(str(data["robot"]), effectors, frames, metadata)

    def save(self, path: str | Path) -> Path:
        """Write the proxy as YAML (inverse of :meth:`load`); returns the path."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        effector_metadata = self.metadata.get("effectors", {})
        data = {"robot": self.robot}
        data.update({k: v for k, v in self.metadata.items() if k != "effectors"})
        data["effectors"] = {name: {"frame": self.frames[name], **effector_metadata.get(name, {}),
                                    "mixture": gmm.to_dict()}
                             for name, gmm in self.effectors.items()}
        path.write_text(yaml.safe_dump(data, sort_keys=False, width=120, default_flow_style=None))
        return path

    def _check(self, name: str, mode: str) -> None:
        if mode not in MODES:
            raise ValueError(f"mode '{mode}' is not one of {MODES}")
        if name not in self.effectors:
            raise KeyError(f"no density for effector '{name}' (have {sorted(self.effectors)})")

    def log_likelihood(self, com_world: np.ndarray,
                       contacts: Sequence[tuple[str, np.ndarray]], mode: str = "product") -> np.ndarray:
        """log p(c | contacts), up to a constant (numpy).

        Args:
            com_world: CoM [m], shape (3,) or (..., 3).
            contacts: (effector name, transform_contact_to_world (4, 4)) of the
                effectors in contact.
            mode: ``product`` (Σ_i log p_i) or ``min`` (min_i log p_i).

        Returns:
            Shape of com_world without its last axis; 0 with no contact.
        """
        com_world = np.asarray(com_world, float)
        logs = []
        for name, transform_contact_to_world in contacts:
            self._check(name, mode)
            transform = np.asarray(transform_contact_to_world, float)
            rotation, position = transform[:3, :3], transform[:3, 3]
            com_in_contact = (com_world - position) @ rotation  # R^T (c - p), row-wise
            logs.append(self.effectors[name].logpdf(com_in_contact))
        if not logs:
            return np.zeros(com_world.shape[:-1])
        stacked = np.stack(logs)
        return stacked.sum(axis=0) if mode == "product" else stacked.min(axis=0)

    def casadi_log_likelihood(self, com_sym, contacts: Sequence[tuple], mode: str = "product"):
        """log p(c | contacts) as a CasADi expression, activity-weighted.

        ``product``: Σ_i a_i log p_i(R_iᵀ (c − p_i)). ``min``: the smallest
        log p_i over the active contacts (0 when none is active).

        Args:
            com_sym: CoM [m], casadi (3, 1).
            contacts: (effector name, R_world (3, 3), p_world (3,), active)
                tuples; R, p and active may be casadi parameters or numpy.
            mode: ``product`` or ``min``.
        """
        import casadi as ca

        terms, activities = [], []
        for name, rotation_world, position_world, active in contacts:
            self._check(name, mode)
            rotation = rotation_world if isinstance(rotation_world, (ca.SX, ca.MX)) else ca.DM(np.asarray(rotation_world, float))
            position = position_world if isinstance(position_world, (ca.SX, ca.MX)) else ca.DM(np.asarray(position_world, float).reshape(3, 1))
            com_in_contact = ca.mtimes(rotation.T, com_sym - ca.reshape(position, 3, 1))
            terms.append(self.effectors[name].casadi_logpdf(com_in_contact))
            activities.append(active)
        if not terms:
            return ca.DM(0.0)
        if mode == "product":
            return sum(a * t for a, t in zip(activities, terms))
        masked = [ca.if_else(a > 0.5, t, _INACTIVE_LOG_DENSITY) for a, t in zip(activities, terms)]
        any_active = sum(activities)
        return ca.if_else(any_active > 0.5, ca.mmin(ca.vertcat(*masked)), 0.0)
