"""Configurations in which one effector can be in contact, and the CoM seen
from that contact (paper Sec. III-B2 and B5).

Joints are drawn around the reference posture (a Gaussian of a stated spread
truncated to the joint limits; or uniformly within the limits, the paper's
measure, which over-represents bent legs: ``docs/proxy.md``), the base stands
upright at the origin. A draw is kept when the effector's contact normal is within a
stated angle of the vertical (cheap, checked first) and when the robot does
not collide with itself (coal, through Pinocchio's geometry model).
"""

from __future__ import annotations

import functools
import math
import multiprocessing
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from centroidal_lpg.exceptions import ConfigError
from centroidal_lpg.robot import CONFIG_DIR, RobotModel, example_robot_data_dir, load_robot

LEARNING_SPEC_PATH = CONFIG_DIR / "proxies" / "learning.yaml"
"""Sampling rules and learning settings of every robot."""


@dataclass(frozen=True)
class ContactRule:
    """When a configuration makes sense for a contact through an effector.

    Attributes:
        effector: Effector name (as in ``config/robots/<robot>.yaml``).
        frame: Its Pinocchio frame.
        normal: ``frame_z`` (the frame's z axis is the contact normal) or a
            joint name (the normal is the unit vector from the effector to
            that joint's origin).
        max_angle_deg: Largest angle between the normal and the vertical [deg].
        axes: ``frame`` (contact-frame axes are the effector frame's) or
            ``base`` (the upright base's).
    """

    effector: str
    frame: str
    normal: str
    max_angle_deg: float
    axes: str

    def to_dict(self) -> dict:
        """Plain dict, for YAML."""
        return {"normal": self.normal, "max_angle_deg": self.max_angle_deg, "axes": self.axes}


JOINT_DISTRIBUTIONS = ("posture", "uniform")
"""``posture``: truncated Gaussian around the reference posture; ``uniform``:
uniform within the limits."""


@dataclass(frozen=True)
class JointSampling:
    """How the actuated joints are drawn.

    Attributes:
        distribution: ``posture`` (each joint ~ N(q_reference, spread²)
            truncated to its range) or ``uniform`` (uniform in its range).
        spread_rad: Standard deviation of the ``posture`` Gaussian [rad]
            (unused by ``uniform``).
        range_clip_rad: Joint ranges are the URDF limits clipped to ± this [rad].
    """

    distribution: str = "posture"
    spread_rad: float = 0.5
    range_clip_rad: float = math.pi

    def to_dict(self) -> dict:
        """Plain dict, for YAML (the spread only where it means something)."""
        out = {"distribution": self.distribution, "range_clip_rad": self.range_clip_rad}
        if self.distribution == "posture":
            out["spread_rad"] = self.spread_rad
        return out


class JointSampler:
    """Draws of the actuated joints q[7:] of one robot under a :class:`JointSampling`."""

    def __init__(self, robot: RobotModel, sampling: JointSampling) -> None:
        from scipy.special import ndtr

        self.sampling = sampling
        self.lower, self.upper = joint_ranges(robot.model, sampling.range_clip_rad)
        self.centre = np.clip(robot.q_reference[7:], self.lower, self.upper)
        if sampling.distribution == "posture":
            # inverse-CDF truncation: one uniform per joint, no rejection loop
            self._cdf_low = ndtr((self.lower - self.centre) / sampling.spread_rad)
            self._cdf_high = ndtr((self.upper - self.centre) / sampling.spread_rad)

    def draw(self, rng: np.random.Generator) -> np.ndarray:
        """One draw of q[7:] [rad] (or [m] for prismatic joints), within the ranges."""
        if self.sampling.distribution == "uniform":
            return rng.uniform(self.lower, self.upper)
        from scipy.special import ndtri

        z = ndtri(rng.uniform(self._cdf_low, self._cdf_high))
        # the clip only guards ndtri(0) = -inf when a bound is > 38 spreads away
        return np.clip(self.centre + self.sampling.spread_rad * z, self.lower, self.upper)


@dataclass(frozen=True)
class LearningSpec:
    """Typed content of ``config/proxies/learning.yaml`` for one robot.

    Attributes:
        robot: Robot name.
        rules: Contact rule per effector.
        joints: How the joints are drawn.
        max_components: Largest mixture size tried.
        kde_samples: Monte Carlo draws of the KL estimate.
        relative_tolerance: Size-selection tolerance (see ``select_size``).
    """

    robot: str
    rules: dict[str, ContactRule]
    joints: JointSampling
    max_components: int
    kde_samples: int
    relative_tolerance: float


def load_learning_spec(robot: str, path: Path = LEARNING_SPEC_PATH) -> LearningSpec:
    """Read the learning settings of ``robot``.

    Raises:
        ConfigError: Unknown robot, effector missing from the robot config,
            an invalid rule or joint distribution.
    """
    data = yaml.safe_load(Path(path).read_text())
    if robot not in data.get("robots", {}):
        raise ConfigError(str(path), f"robots.{robot}", "no learning settings for this robot")
    robot_model = load_robot(robot)
    rules = {}
    for name, rule in data["robots"][robot]["effectors"].items():
        key = f"robots.{robot}.effectors.{name}"
        if name not in robot_model.config.effectors:
            raise ConfigError(str(path), key, f"'{name}' is not an effector of {robot}")
        normal = str(rule.get("normal", "frame_z"))
        if normal != "frame_z" and not robot_model.model.existJointName(normal):
            raise ConfigError(str(path), f"{key}.normal", f"no joint '{normal}'")
        axes = str(rule.get("axes", "frame"))
        if axes not in ("frame", "base"):
            raise ConfigError(str(path), f"{key}.axes", f"'{axes}' is not frame/base")
        angle = float(rule.get("max_angle_deg", 30.0))
        if not 0.0 < angle <= 180.0:
            raise ConfigError(str(path), f"{key}.max_angle_deg", "must be in (0, 180]")
        rules[name] = ContactRule(name, robot_model.config.effectors[name].frame, normal, angle, axes)
    joints = dict(data.get("joint_sampling", {}))
    distribution = str(joints.get("distribution", "posture"))
    if distribution not in JOINT_DISTRIBUTIONS:
        raise ConfigError(str(path), "joint_sampling.distribution",
                          f"'{distribution}' is not one of {', '.join(JOINT_DISTRIBUTIONS)}")
    spread = float(joints.get("spread_rad", 0.5))
    if not spread > 0.0:
        raise ConfigError(str(path), "joint_sampling.spread_rad", "must be > 0")
    sampling = JointSampling(distribution, spread, float(joints.get("range_clip_rad", math.pi)))
    return LearningSpec(robot, rules, sampling,
                        int(data.get("max_components", 15)), int(data.get("kde_samples", 5000)),
                        float(data.get("relative_tolerance", 0.05)))


def joint_ranges(model, clip: float) -> tuple[np.ndarray, np.ndarray]:
    """Sampling range of the actuated joints (q[7:]) [rad], clipped to ±clip."""
    return (np.maximum(model.lowerPositionLimit[7:], -clip),
            np.minimum(model.upperPositionLimit[7:], clip))


class CollisionChecker:
    """Self-collision test with the URDF's collision geometry (coal).

    Pairs the SRDF disables (adjacent links, always-touching parts) are
    removed, as for the robot's own planners.
    """

    def __init__(self, robot: RobotModel) -> None:
        import pinocchio as pin

        self._model = robot.model
        self._data = robot.model.createData()
        package_root = example_robot_data_dir().parent.parent  # resolves package://example-robot-data/
        self.geometry_model = pin.buildGeomFromUrdf(robot.model, str(robot.config.urdf_path),
                                                    pin.GeometryType.COLLISION,
                                                    package_dirs=[str(package_root)])
        self.geometry_model.addAllCollisionPairs()
        pin.removeCollisionPairs(robot.model, self.geometry_model, str(robot.config.srdf_path))
        self._geometry_data = pin.GeometryData(self.geometry_model)

    def collides(self, q: np.ndarray) -> bool:
        """Whether any active pair is in collision at configuration q."""
        import pinocchio as pin

        return bool(pin.computeCollisions(self._model, self._data, self.geometry_model,
                                          self._geometry_data, q, True))


def normal_angle(robot: RobotModel, data, rule: ContactRule) -> float:
    """Angle between the contact normal and the world vertical [rad], from
    the frame placements already in ``data`` (framesForwardKinematics)."""
    frame_id = robot.frame_ids[rule.effector]
    placement = data.oMf[frame_id]
    if rule.normal == "frame_z":
        normal = placement.rotation[:, 2]
    else:
        normal = data.oMi[robot.model.getJointId(rule.normal)].translation - placement.translation
        normal = normal / np.linalg.norm(normal)
    return math.acos(max(-1.0, min(1.0, float(normal[2]))))


def com_in_contact_frame(robot: RobotModel, data, rule: ContactRule, com_world: np.ndarray) -> np.ndarray:
    """CoM [m] in the contact frame of ``rule`` (placements already in data)."""
    placement = data.oMf[robot.frame_ids[rule.effector]]
    rotation = placement.rotation if rule.axes == "frame" else data.oMi[1].rotation
    return rotation.T @ (com_world - placement.translation)


@dataclass(frozen=True)
class SampleSet:
    """Accepted configurations of one effector and their CoM.

    Attributes:
        effector: Effector name.
        rule: The rule every configuration satisfies.
        configurations: Accepted q, shape (N, nq).
        com_in_contact: CoM in the contact frame [m], shape (N, 3).
        drawn: Uniform draws needed.
        rejected_normal: Draws rejected by the normal rule.
        rejected_collision: Draws (with a valid normal) rejected by collision.
        elapsed_s: Wall-clock time of the sampling [s].
    """

    effector: str
    rule: ContactRule
    configurations: np.ndarray
    com_in_contact: np.ndarray
    drawn: int
    rejected_normal: int
    rejected_collision: int
    elapsed_s: float

    @property
    def samples_per_s(self) -> float:
        """Accepted configurations per second of wall-clock time."""
        return len(self.com_in_contact) / self.elapsed_s


@functools.lru_cache(maxsize=None)
def collision_checker(robot_name: str) -> CollisionChecker:
    """Cached :class:`CollisionChecker` of a robot (one per process)."""
    return CollisionChecker(load_robot(robot_name))


def _sample_chunk(robot_name: str, rule: ContactRule, joints: JointSampling, n_accept: int,
                  seed: np.random.SeedSequence) -> tuple[np.ndarray, np.ndarray, int, int, int]:
    """Draw until n_accept configurations pass; one process, one seed."""
    import pinocchio as pin

    robot = load_robot(robot_name)
    checker = collision_checker(robot_name)
    data = robot.model.createData()
    rng = np.random.default_rng(seed)
    sampler = JointSampler(robot, joints)
    q = robot.q_reference.copy()
    q[:7] = [0, 0, 0, 0, 0, 0, 1]  # upright base at the origin
    max_angle = math.radians(rule.max_angle_deg)
    configurations, coms = [], []
    drawn = rejected_normal = rejected_collision = 0
    while len(coms) < n_accept:
        q[7:] = sampler.draw(rng)
        drawn += 1
        pin.framesForwardKinematics(robot.model, data, q)
        if normal_angle(robot, data, rule) > max_angle:
            rejected_normal += 1
            continue
        if checker.collides(q):
            rejected_collision += 1
            continue
        com_world = pin.centerOfMass(robot.model, data, q, False)
        configurations.append(q.copy())
        coms.append(com_in_contact_frame(robot, data, rule, com_world))
    return np.array(configurations), np.array(coms), drawn, rejected_normal, rejected_collision


def pool_context():
    """``fork`` (fast, works from any ``__main__``), or ``forkserver`` when the
    caller runs other Python threads (an rclpy executor), which fork would
    copy mid-lock."""
    import threading

    others = [t for t in threading.enumerate()
              if t is not threading.main_thread() and type(t).__name__ != "TMonitor"]  # tqdm's own
    return multiprocessing.get_context("forkserver" if others else "fork")


def _apply(call: tuple) -> tuple:
    function, arguments = call
    return function(*arguments)


def run_chunks(function, tasks: list[tuple], total: int, description: str, processes: int,
               progress: bool) -> list:
    """``function(*task)`` for every task, in order, serially or in a pool of
    ``processes`` workers, under one progress bar of ``total`` samples (each
    result's second item holds the chunk's samples)."""
    from tqdm import tqdm

    results = []
    with tqdm(total=total, desc=description, unit="cfg", disable=not progress, leave=False) as bar:
        if processes == 1 or len(tasks) == 1:
            for task in tasks:
                results.append(function(*task))
                bar.update(len(results[-1][1]))
        else:
            with pool_context().Pool(min(processes, len(tasks))) as pool:
                for result in pool.imap(_apply, [(function, task) for task in tasks]):
                    results.append(result)
                    bar.update(len(result[1]))
    return results


def sample_effector(robot_name: str, rule: ContactRule, n_samples: int, seed: np.random.SeedSequence,
                    joints: JointSampling = JointSampling(), processes: int | None = None,
                    chunk_size: int = 500, progress: bool = True) -> SampleSet:
    """Sample n_samples configurations valid for a contact through ``rule.effector``.

    The work is cut into chunks of ``chunk_size`` accepted samples, each with
    its own child seed, so the result depends on the seed only, not on the
    number of processes.

    Args:
        robot_name: Robot config name.
        rule: Contact rule of the effector.
        n_samples: Accepted configurations wanted.
        seed: Seed sequence of this effector.
        joints: How the joints are drawn.
        processes: Worker processes (default: every core); 1 runs in-process.
        chunk_size: Accepted samples per chunk.
        progress: Show a tqdm bar over chunks.
    """
    sizes = [chunk_size] * (n_samples // chunk_size)
    if n_samples % chunk_size:
        sizes.append(n_samples % chunk_size)
    tasks = [(robot_name, rule, joints, size, child)
             for size, child in zip(sizes, seed.spawn(len(sizes)))]
    processes = processes or multiprocessing.cpu_count()
    start = time.perf_counter()
    results = run_chunks(_sample_chunk, tasks, n_samples, f"sampling {rule.effector}", processes, progress)
    elapsed = time.perf_counter() - start
    return SampleSet(rule.effector, rule, np.concatenate([r[0] for r in results]),
                     np.concatenate([r[1] for r in results]), sum(r[2] for r in results),
                     sum(r[3] for r in results), sum(r[4] for r in results), elapsed)
