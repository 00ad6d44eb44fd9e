"""Robot descriptions: typed config from ``config/robots/<name>.yaml`` and the
Pinocchio model it names (URDFs from example-robot-data)."""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from .contacts import ReachLimits
from .exceptions import ConfigError

CONFIG_DIR = Path(__file__).resolve().parents[2] / "config"
"""The repository's ``config/`` folder."""


def example_robot_data_dir() -> Path:
    """Folder ``robots/`` of the installed example-robot-data package."""
    import cmeel  # example-robot-data is a cmeel (data-only) package

    path = Path(cmeel.__file__).resolve().parent.parent / "cmeel.prefix" / "share" \
        / "example-robot-data" / "robots"
    if not path.is_dir():
        import sysconfig

        path = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix" / "share" \
            / "example-robot-data" / "robots"
    return path


@dataclass(frozen=True)
class EffectorConfig:
    """An effector that can make contact.

    Attributes:
        name: Effector name used in plans (e.g. ``left_sole``).
        frame: Pinocchio frame of the contact (z axis = contact normal).
        kind: ``planar`` (a rectangular sole, four corner points) or ``point``.
        half_length: Half extent of the sole along the frame's x [m] (planar).
        half_width: Half extent of the sole along the frame's y [m] (planar).
    """

    name: str
    frame: str
    kind: str
    half_length: float = 0.0
    half_width: float = 0.0

    @property
    def points_in_contact_frame(self) -> np.ndarray:
        """Contact points in the effector frame [m], shape (P, 3): 4 sole
        corners for a planar contact, the origin for a point contact."""
        if self.kind == "point":
            return np.zeros((1, 3))
        lx, ly = self.half_length, self.half_width
        return np.array([[lx, ly, 0.0], [lx, -ly, 0.0], [-lx, -ly, 0.0], [-lx, ly, 0.0]])


@dataclass(frozen=True)
class RobotConfig:
    """Typed content of ``config/robots/<name>.yaml``.

    Attributes:
        name: Robot name.
        urdf: URDF path relative to example-robot-data's ``robots/``.
        srdf: SRDF path (reference postures) relative to the same folder.
        reference_posture: Name of the SRDF posture used as q0.
        default_friction: Friction coefficient of a patch that gives 0.
        effectors: Effectors by name.
        reach: Coarse reachability limits for plan validation.
    """

    name: str
    urdf: str
    srdf: str
    reference_posture: str
    default_friction: float
    effectors: dict[str, EffectorConfig]
    reach: ReachLimits

    @property
    def urdf_path(self) -> Path:
        """Absolute URDF path."""
        return example_robot_data_dir() / self.urdf

    @property
    def srdf_path(self) -> Path:
        """Absolute SRDF path."""
        return example_robot_data_dir() / self.srdf


def _require(data: dict, key: str, path: Path):
    if key not in data:
        raise ConfigError(str(path), key, "missing")
    return data[key]


@functools.lru_cache(maxsize=None)
def load_robot_config(name: str, config_dir: Path = CONFIG_DIR) -> RobotConfig:
    """Read and validate ``config/robots/<name>.yaml``.

    Raises:
        ConfigError: Missing file, key or invalid value.
    """
    path = Path(config_dir) / "robots" / f"{name}.yaml"
    if not path.is_file():
        known = sorted(p.stem for p in (Path(config_dir) / "robots").glob("*.yaml"))
        raise ConfigError(str(path), "robot", f"unknown robot '{name}' (known: {', '.join(known)})")
    data = yaml.safe_load(path.read_text())
    effectors = {}
    for eff_name, eff in _require(data, "effectors", path).items():
        kind = eff.get("kind", "point")
        if kind not in ("planar", "point"):
            raise ConfigError(str(path), f"effectors.{eff_name}.kind", f"'{kind}' is not planar/point")
        effector = EffectorConfig(eff_name, str(_require(eff, "frame", path)), kind,
                                  float(eff.get("half_length", 0.0)), float(eff.get("half_width", 0.0)))
        if kind == "planar" and min(effector.half_length, effector.half_width) <= 0:
            raise ConfigError(str(path), f"effectors.{eff_name}", "planar sole needs half_length, half_width > 0")
        effectors[eff_name] = effector
    friction = float(data.get("default_friction", 0.5))
    if friction <= 0:
        raise ConfigError(str(path), "default_friction", "must be > 0")
    reach = ReachLimits(**data.get("reach", {}))
    return RobotConfig(str(_require(data, "name", path)), str(_require(data, "urdf", path)),
                       str(_require(data, "srdf", path)), str(_require(data, "reference_posture", path)),
                       friction, effectors, reach)


class RobotModel:
    """Pinocchio model of a robot with its config and reference posture.

    Attributes:
        config: The robot's config.
        model: ``pinocchio.Model`` with a free-flyer root joint.
        data: A ``pinocchio.Data`` for it.
        q_reference: Reference configuration (SRDF posture), shape (nq,).
        mass: Total mass [kg].
    """

    def __init__(self, config: RobotConfig) -> None:
        import pinocchio as pin

        self.config = config
        self.model = pin.buildModelFromUrdf(str(config.urdf_path), pin.JointModelFreeFlyer())
        pin.loadReferenceConfigurations(self.model, str(config.srdf_path))
        self.data = self.model.createData()
        self.q_reference = np.array(self.model.referenceConfigurations[config.reference_posture])
        self.mass = float(pin.computeTotalMass(self.model))
        self.frame_ids = {name: self.model.getFrameId(e.frame) for name, e in config.effectors.items()}
        for name, frame_id in self.frame_ids.items():
            if frame_id >= self.model.nframes:
                raise ConfigError(config.name, f"effectors.{name}.frame", f"no frame '{config.effectors[name].frame}'")

    def transform_effector_to_world(self, q: np.ndarray, effector: str) -> np.ndarray:
        """Placement of an effector frame for configuration ``q``, shape (4, 4)."""
        import pinocchio as pin

        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.frame_ids[effector]].homogeneous.copy()

    def com(self, q: np.ndarray) -> np.ndarray:
        """Centre of mass [m] for configuration ``q``, shape (3,)."""
        import pinocchio as pin

        return pin.centerOfMass(self.model, self.data, q).copy()


@functools.lru_cache(maxsize=None)
def load_robot(name: str) -> RobotModel:
    """Cached ``RobotModel`` of ``config/robots/<name>.yaml``."""
    return RobotModel(load_robot_config(name))
