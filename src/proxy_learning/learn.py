"""The off-line learning of a robot's proxy (paper Sec. III-B5): per
effector, sample, build the KDE, fit mixtures of 1..K components by EM, score
them by KL(KDE ‖ GMM) and keep the size where the divergence stops improving."""

from __future__ import annotations

import importlib.metadata
import platform
import time
import zlib
from dataclasses import dataclass

import numpy as np
from threadpoolctl import threadpool_limits
from tqdm import tqdm

from .divergence import kl_from_log_densities, select_size
from .gmm import EmSettings, GaussianMixture, fit_gmm
from .kde import IsotropicKde
from .proxy import KinematicProxy
from .sampling import LearningSpec, SampleSet, load_learning_spec, sample_effector


@dataclass(frozen=True)
class SizeSweep:
    """Mixtures of every size fitted to one effector's samples.

    Attributes:
        kde: The ground truth.
        sizes: Sizes tried.
        mixtures: Fitted mixture per size.
        kl: KL(KDE ‖ GMM) per size [nats].
        kl_stderr: Monte Carlo standard error per size [nats].
        chosen_size: Size picked by ``select_size``.
        fit_s: Time of the KDE draws, EM fits and KL estimates [s].
    """

    kde: IsotropicKde
    sizes: list[int]
    mixtures: list[GaussianMixture]
    kl: list[float]
    kl_stderr: list[float]
    chosen_size: int
    fit_s: float

    @property
    def chosen(self) -> GaussianMixture:
        """The mixture of the chosen size."""
        return self.mixtures[self.sizes.index(self.chosen_size)]


@dataclass(frozen=True)
class EffectorLearning:
    """Samples and size sweep of one effector."""

    samples: SampleSet
    sweep: SizeSweep


@dataclass(frozen=True)
class LearnResult:
    """Outcome of :func:`learn_proxy`.

    Attributes:
        proxy: The learnt proxy (what the YAML holds).
        effectors: Per-effector samples and sweeps.
        sampling_s: Total sampling time [s].
        fit_s: Total KDE + EM + KL time [s].
    """

    proxy: KinematicProxy
    effectors: dict[str, EffectorLearning]
    sampling_s: float
    fit_s: float


def effector_seeds(seed: int, effector: str) -> list[np.random.SeedSequence]:
    """Independent seeds (sampling, KL draws, EM) of one effector, stable
    across runs and independent of the other effectors."""
    return np.random.SeedSequence([seed, zlib.crc32(effector.encode())]).spawn(3)


def sweep_sizes(com: np.ndarray, sizes: list[int], kl_samples: int, relative_tolerance: float,
                seeds: list[np.random.SeedSequence], em: EmSettings = EmSettings(),
                progress: bool = True, label: str = "") -> SizeSweep:
    """Fit one mixture per size and estimate KL(KDE ‖ GMM) for each.

    The same KDE draws serve every size (common random numbers), so the
    curve's shape is not blurred by independent Monte Carlo noise.
    """
    start = time.perf_counter()
    kde = IsotropicKde.from_samples(com)
    draws = kde.sample(kl_samples, np.random.default_rng(seeds[0]))
    with threadpool_limits(limits=1, user_api="blas"):  # see fit_gmm: threads only contend here
        log_kde = kde.logpdf(draws)
    em_rng = np.random.default_rng(seeds[1])
    mixtures, kl, stderr = [], [], []
    for size in tqdm(sizes, desc=f"EM {label}", unit="size", disable=not progress, leave=False):
        mixture = fit_gmm(com, size, em_rng, em).mixture
        estimate = kl_from_log_densities(log_kde, mixture.logpdf(draws))
        mixtures.append(mixture)
        kl.append(estimate.value)
        stderr.append(estimate.stderr)
    chosen = select_size(sizes, kl, stderr, relative_tolerance)
    return SizeSweep(kde, list(sizes), mixtures, kl, stderr, chosen, time.perf_counter() - start)


def library_versions() -> dict[str, str]:
    """Versions of what the learning depends on."""
    versions = {"python": platform.python_version()}
    for package in ("numpy", "scipy", "pin", "coal", "example-robot-data", "casadi"):
        try:
            versions[package] = importlib.metadata.version(package)
        except importlib.metadata.PackageNotFoundError:
            versions[package] = "not installed"
    return versions


def learn_proxy(robot: str, n_samples: int, seed: int, spec: LearningSpec | None = None,
                processes: int | None = None, max_components: int | None = None,
                effectors: list[str] | None = None, progress: bool = True) -> LearnResult:
    """Learn the proxy of ``robot`` (every effector of its learning spec).

    Args:
        robot: Robot config name.
        n_samples: Accepted configurations per effector.
        seed: Root seed; the result depends only on it and the settings.
        spec: Learning settings (default: ``config/proxies/learning.yaml``).
        processes: Sampling processes (default: every core).
        max_components: Largest size tried (default: the spec's).
        effectors: Subset of effectors (default: all in the spec).
        progress: tqdm bars.
    """
    spec = spec or load_learning_spec(robot)
    sizes = list(range(1, (max_components or spec.max_components) + 1))
    learnt: dict[str, EffectorLearning] = {}
    sampling_s = fit_s = 0.0
    for name in effectors or list(spec.rules):
        rule = spec.rules[name]
        seeds = effector_seeds(seed, name)
        samples = sample_effector(robot, rule, n_samples, seeds[0], spec.joints,
                                  processes=processes, progress=progress)
        sweep = sweep_sizes(samples.com_in_contact, sizes, spec.kde_samples, spec.relative_tolerance,
                            seeds[1:], progress=progress, label=name)
        sampling_s += samples.elapsed_s
        fit_s += sweep.fit_s
        learnt[name] = EffectorLearning(samples, sweep)
        if progress:
            tqdm.write(f"{robot}/{name}: {samples.samples_per_s:.0f} samples/s, "
                       f"chosen size {sweep.chosen_size}, KL {sweep.kl[sweep.sizes.index(sweep.chosen_size)]:.3f}")
    metadata = {
        "command": f"python -m proxy_learning learn --robot {robot} --samples {n_samples} --seed {seed}",
        "seed": seed,
        "samples_per_effector": n_samples,
        "density": "CoM [m] in each effector's contact frame; log p in log(1/m^3)",
        "sampling": {"joints": spec.joints.to_dict(),
                     "base": "upright at the origin; vertical = base z",
                     "collision": "coal self-collision, SRDF-disabled pairs excluded"},
        "kde": {"kernel": "isotropic Gaussian", "bandwidth_rule": "Silverman, sigma = sqrt(mean axis variance)"},
        "selection": {"kl_estimator": "Monte Carlo over KDE draws", "kl_samples": spec.kde_samples,
                      "relative_tolerance": spec.relative_tolerance},
        "library_versions": library_versions(),
        "effectors": {},
    }
    for name, item in learnt.items():
        s, w = item.samples, item.sweep
        metadata["effectors"][name] = {
            "rule": s.rule.to_dict(),
            "samples": len(s.com_in_contact),
            "draws": s.drawn,
            "rejected_normal": s.rejected_normal,
            "rejected_collision": s.rejected_collision,
            "kde_bandwidth_m": w.kde.bandwidth,
            "chosen_size": w.chosen_size,
            "kl_curve": {"sizes": w.sizes, "kl": w.kl, "stderr": w.kl_stderr},
        }
    proxy = KinematicProxy(robot, {name: item.sweep.chosen for name, item in learnt.items()},
                           {name: spec.rules[name].frame for name in learnt}, metadata)
    return LearnResult(proxy, learnt, sampling_s, fit_s)
