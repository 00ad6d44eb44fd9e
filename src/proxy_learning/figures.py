"""The paper's validation figures for the proxy (Fig. 2, 3, 5, 6, 11) as PNG.

Level sets are highest-density regions: the contour of mass α encloses the
smallest region holding a fraction α of the distribution (the paper's
"isolines of the cumulative distribution").
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .gmm import GaussianMixture
from .kde import IsotropicKde
from .proxy import KinematicProxy

PROJECTIONS = (("Y-Z", (1, 2)), ("X-Z", (0, 2)), ("X-Y", (0, 1)))
"""Projections of Fig. 2: (label, kept axes)."""

LEVELS = (0.25, 0.5, 0.75, 0.95)
"""Masses of the highest-density level sets drawn."""

AXIS_NAMES = "XYZ"


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def hpd_thresholds(density: np.ndarray, masses=LEVELS) -> np.ndarray:
    """Density values whose super-level sets hold ``masses`` of a gridded
    density (any normalisation), increasing so contour() accepts them."""
    values = np.sort(density.ravel())[::-1]
    cumulative = np.cumsum(values) / values.sum()
    thresholds = [values[min(np.searchsorted(cumulative, m), len(values) - 1)] for m in masses]
    return np.array(sorted(thresholds))


def _grid(lower: np.ndarray, upper: np.ndarray, resolution: int) -> tuple[list[np.ndarray], np.ndarray]:
    axes = [np.linspace(lo, hi, resolution) for lo, hi in zip(lower, upper)]
    mesh = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
    return axes, mesh


def plot_density_projections(kde: IsotropicKde, mixtures: dict[str, GaussianMixture], path: Path,
                             title: str, resolution: int = 90) -> Path:
    """Fig. 2: the KDE (first row) and each mixture (next rows) projected on
    the Y-Z, X-Z and X-Y planes, on a shared colour scale per column."""
    plt = _pyplot()
    lower = np.percentile(kde.points, 0.5, axis=0) - 3 * kde.bandwidth
    upper = np.percentile(kde.points, 99.5, axis=0) + 3 * kde.bandwidth
    rows = [("KDE", kde)] + [(label, gmm) for label, gmm in mixtures.items()]
    fig, axes = plt.subplots(len(rows), 3, figsize=(12, 3.2 * len(rows)), squeeze=False)
    for column, (label, kept) in enumerate(PROJECTIONS):
        grid_axes, mesh = _grid(lower[list(kept)], upper[list(kept)], resolution)
        densities = [np.exp(density.marginal(kept).logpdf(mesh)) for _, density in rows]
        vmax = max(d.max() for d in densities)
        for row, ((name, _), density) in enumerate(zip(rows, densities)):
            ax = axes[row, column]
            ax.imshow(density.T, origin="lower", extent=(*grid_axes[0][[0, -1]], *grid_axes[1][[0, -1]]),
                      vmin=0.0, vmax=vmax, cmap="viridis", aspect="equal")
            ax.contour(grid_axes[0], grid_axes[1], density.T, hpd_thresholds(density), colors="w", linewidths=0.6)
            ax.set_title(f"{name}, {label} projection", fontsize=9)
            ax.set_xlabel(f"{AXIS_NAMES[kept[0]]} [m]")
            ax.set_ylabel(f"{AXIS_NAMES[kept[1]]} [m]")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def plot_kl_curves(proxies: list[KinematicProxy], path: Path) -> Path:
    """Fig. 3: KL(KDE ‖ GMM) against the mixture size, per effector, with
    the chosen size marked; one panel per robot."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(proxies), figsize=(6 * len(proxies), 4), squeeze=False)
    for ax, proxy in zip(axes[0], proxies):
        for name, entry in proxy.metadata["effectors"].items():
            curve = entry["kl_curve"]
            line, = ax.plot(curve["sizes"], curve["kl"], marker="o", ms=3, label=f"{name} (K={entry['chosen_size']})")
            ax.fill_between(curve["sizes"], np.subtract(curve["kl"], curve["stderr"]),
                            np.add(curve["kl"], curve["stderr"]), color=line.get_color(), alpha=0.2)
            chosen = curve["sizes"].index(entry["chosen_size"])
            ax.plot(entry["chosen_size"], curve["kl"][chosen], marker="*", ms=14, color=line.get_color())
        ax.set_xlabel("number of Gaussians K")
        ax.set_ylabel("KL(KDE || GMM) [nats]")
        ax.set_title(f"{proxy.robot}: {proxy.metadata.get('samples_per_effector')} samples per effector")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def compare_with_ground_truth(proxy: KinematicProxy, placements: dict[str, np.ndarray], com_world: np.ndarray,
                              mode: str, resolution: float = 0.025) -> dict:
    """Approximation (product or min of the per-effector densities) against
    a ground-truth CoM sample of the same contacts, on a 3D world grid.

    Returns:
        Gridded densities and the numbers: mean offset [m], share of the
        ground truth inside the approximation's 90 % region, and the volumes
        of both 90 % regions [m^3].
    """
    lower = com_world.min(axis=0) - 0.3
    upper = com_world.max(axis=0) + 0.3
    axes = [np.arange(lo, hi + resolution, resolution) for lo, hi in zip(lower, upper)]
    mesh = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
    log_approx = proxy.log_likelihood(mesh, list(placements.items()), mode)
    approx = np.exp(log_approx - log_approx.max())
    approx_total = approx.sum()
    approx /= approx_total
    kde = IsotropicKde.from_samples(com_world)
    truth = np.exp(kde.logpdf(mesh))
    truth /= truth.sum()
    cell = resolution ** 3
    approx_90 = hpd_thresholds(approx, (0.9,))[0]
    truth_90 = hpd_thresholds(truth, (0.9,))[0]
    log_at_truth = proxy.log_likelihood(com_world, list(placements.items()), mode) - log_approx.max()
    approx_mean = np.einsum("ijk,ijkl->l", approx, mesh)
    return {
        "axes": axes, "approx": approx, "kde": kde,
        "metrics": {
            "mode": mode,
            "ground_truth_samples": len(com_world),
            "truth_mean_m": com_world.mean(axis=0).tolist(),
            "approx_mean_m": approx_mean.tolist(),
            "mean_offset_m": float(np.linalg.norm(approx_mean - com_world.mean(axis=0))),
            "truth_share_in_approx_90": float(np.mean(np.exp(log_at_truth) / approx_total >= approx_90)),
            "volume_90_truth_m3": float(np.sum(truth >= truth_90) * cell),
            "volume_90_approx_m3": float(np.sum(approx >= approx_90) * cell),
        },
    }


def plot_independence(proxy: KinematicProxy, scenarios: list[tuple[str, dict[str, np.ndarray], np.ndarray]],
                      mode: str, path: Path) -> list[dict]:
    """Fig. 5 (``product``) or Fig. 6 (``min``): level sets of the ground
    truth (solid) and of the approximation (dashed) in the sagittal (X-Z) and
    frontal (Y-Z) planes, one row per contact set.

    Args:
        proxy: The learnt proxy.
        scenarios: (label, placements by effector, ground-truth CoM (N, 3)).
        mode: ``product`` or ``min``.
        path: PNG to write.

    Returns:
        The metrics of each scenario.
    """
    plt = _pyplot()
    fig, axes = plt.subplots(len(scenarios), 2, figsize=(11, 4.2 * len(scenarios)), squeeze=False)
    all_metrics = []
    for row, (label, placements, com_world) in enumerate(scenarios):
        result = compare_with_ground_truth(proxy, placements, com_world, mode)
        all_metrics.append({"scenario": label, "contacts": sorted(placements), **result["metrics"]})
        for column, (plane, kept, dropped) in enumerate((("sagittal X-Z", (0, 2), 1), ("frontal Y-Z", (1, 2), 0))):
            ax = axes[row, column]
            grid_x, grid_y = result["axes"][kept[0]], result["axes"][kept[1]]
            approx_2d = result["approx"].sum(axis=dropped)
            mesh = np.stack(np.meshgrid(grid_x, grid_y, indexing="ij"), axis=-1)
            truth_2d = np.exp(result["kde"].marginal(kept).logpdf(mesh))
            ax.contour(grid_x, grid_y, truth_2d.T, hpd_thresholds(truth_2d), colors="k", linestyles="solid")
            ax.contour(grid_x, grid_y, approx_2d.T, hpd_thresholds(approx_2d), colors="tab:red", linestyles="dashed")
            ax.scatter(com_world[:, kept[0]], com_world[:, kept[1]], s=1, color="0.6", alpha=0.4)
            for name, transform in placements.items():
                ax.plot(transform[kept[0], 3], transform[kept[1], 3], marker="s", color="tab:blue")
                ax.annotate(name, (transform[kept[0], 3], transform[kept[1], 3]), fontsize=7)
            m = result["metrics"]
            ax.set_title(f"{label}, {plane}: truth (solid) vs {mode} (dashed)\n"
                         f"offset {m['mean_offset_m']:.3f} m, truth in approx 90 %: {m['truth_share_in_approx_90']:.2f}",
                         fontsize=9)
            ax.set_xlabel(f"{AXIS_NAMES[kept[0]]} [m]")
            ax.set_ylabel(f"{AXIS_NAMES[kept[1]]} [m]")
            ax.set_aspect("equal")
    fig.suptitle(f"{proxy.robot}: level sets holding {', '.join(f'{int(100 * l)} %' for l in LEVELS)}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return all_metrics


def plot_com_in_foot_frame(com_path_world_with: np.ndarray, com_path_world_without: np.ndarray,
                           foot_transform: np.ndarray, gmm: GaussianMixture, path: Path,
                           title: str = "") -> Path:
    """Fig. 11: CoM paths in the foot frame, with and without the log-pdf
    term, over the level sets of the foot's mixture (X-Z and Y-Z planes),
    with the mixture's mode (star) and the foot's origin (square).

    The view is the mixture's region (mean ± 2.5 σ per axis) and the path
    with the term; a path without the term that leaves it (it may drift by
    metres, nothing bounds its height) is cut at the border, its extent noted.

    Args:
        com_path_world_with: CoM path of the OCP with the proxy term [m], (N, 3).
        com_path_world_without: Same without it [m], (M, 3).
        foot_transform: transform_foot_to_world, (4, 4), or one per CoM
            sample (N, 4, 4) when the foot moves (same N for both paths).
        gmm: The foot's CoM density (in the foot frame).
        path: PNG to write.
        title: Figure title (e.g. which proxy).
    """
    plt = _pyplot()

    def to_foot(com_world: np.ndarray) -> np.ndarray:
        transform = np.asarray(foot_transform, float)
        if transform.ndim == 2:
            return (np.asarray(com_world) - transform[:3, 3]) @ transform[:3, :3]
        return np.einsum("nji,nj->ni", transform[:, :3, :3], np.asarray(com_world) - transform[:, :3, 3])

    with_local, without_local = to_foot(com_path_world_with), to_foot(com_path_world_without)
    fig, axes = plt.subplots(1, 2, figsize=(11, 5.5))
    spread = np.sqrt(np.max(np.diagonal(gmm.covariances, axis1=1, axis2=2), axis=0))
    mode = gmm.mode()
    for ax, (plane, kept) in zip(axes, (("sagittal X-Z", (0, 2)), ("frontal Y-Z", (1, 2)))):
        kept = list(kept)
        lower = np.minimum(with_local[:, kept].min(axis=0), gmm.mean()[kept] - 2.5 * spread[kept])
        upper = np.maximum(with_local[:, kept].max(axis=0), gmm.mean()[kept] + 2.5 * spread[kept])
        lower[1] = min(lower[1], -0.05)  # keep the foot in view
        grid_axes, mesh = _grid(lower, upper, 120)
        density = np.exp(gmm.marginal(tuple(kept)).logpdf(mesh))
        ax.contourf(grid_axes[0], grid_axes[1], density.T, levels=20, cmap="Greys")
        ax.contour(grid_axes[0], grid_axes[1], density.T, hpd_thresholds(density), colors="k", linewidths=0.6)
        ax.plot(with_local[:, kept[0]], with_local[:, kept[1]], color="tab:green", lw=2, label="with -log p")
        outside = np.any((without_local[:, kept] < lower) | (without_local[:, kept] > upper), axis=1)
        label = "without -log p" + (f" ({int(outside.sum())} of {len(outside)} points outside, "
                                    f"up to {AXIS_NAMES[kept[1]]} = {without_local[:, kept[1]].max():.1f} m)"
                                    if outside.any() else "")
        ax.plot(without_local[:, kept[0]], without_local[:, kept[1]], color="tab:red", lw=2, ls="--", label=label)
        ax.plot(*mode[kept], marker="*", ms=14, color="tab:orange", ls="none",
                label=f"3D mode ({mode[kept[0]]:+.2f}, {mode[kept[1]]:.2f}) m")
        ax.plot(0.0, 0.0, marker="s", ms=8, color="tab:blue", ls="none", label="foot frame origin")
        ax.set_xlim(lower[0], upper[0])
        ax.set_ylim(lower[1], upper[1])
        ax.set_xlabel(f"{AXIS_NAMES[kept[0]]} in foot frame [m]")
        ax.set_ylabel(f"{AXIS_NAMES[kept[1]]} in foot frame [m]")
        ax.set_title(plane)
        ax.set_aspect("equal")
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.12))
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def talos_contact_sets() -> list[tuple[str, dict[str, np.ndarray]]]:
    """The 2, 3 and 4 contact sets of Fig. 5 for TALOS: feet as in the
    reference posture; hands on rails 0.3 m ahead, 0.4 m aside, 0.8 m high."""
    from centroidal_lpg.robot import load_robot

    robot = load_robot("talos")
    feet = {name: robot.transform_effector_to_world(robot.q_reference, name) for name in ("left_sole", "right_sole")}

    def point(position) -> np.ndarray:
        transform = np.eye(4)
        transform[:3, 3] = position
        return transform

    right_hand, left_hand = point([0.3, -0.4, 0.8]), point([0.3, 0.4, 0.8])
    return [("2 contacts", feet), ("3 contacts", {**feet, "right_gripper": right_hand}),
            ("4 contacts", {**feet, "right_gripper": right_hand, "left_gripper": left_hand})]


def make_figures(out_dir: Path, joint_samples: int = 1000, fig2_samples: int | None = None,
                 processes: int | None = None, progress: bool = True) -> dict:
    """Write Fig. 2, 3, 5, 6 (TALOS; Fig. 3 also Solo-12) and proxy_figures.json.

    Fig. 2 re-samples the right sole with the seed and sample count recorded
    in config/proxies/talos.yaml (deterministic), so it shows the very data
    the committed proxy was fitted to.
    """
    from .learn import effector_seeds, sweep_sizes
    from .multi_contact import ContactSet, sample_joint_contacts
    from .sampling import load_learning_spec, sample_effector

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    talos = KinematicProxy.load("talos")
    solo = KinematicProxy.load("solo12")
    spec = load_learning_spec("talos")
    seed = int(talos.metadata["seed"])
    n_fig2 = fig2_samples or int(talos.metadata["samples_per_effector"])
    seeds = effector_seeds(seed, "right_sole")
    samples = sample_effector("talos", spec.rules["right_sole"], n_fig2, seeds[0], spec.joints,
                              processes=processes, progress=progress)
    sweep = sweep_sizes(samples.com_in_contact, [3, 5, 7], spec.kde_samples, spec.relative_tolerance,
                        seeds[1:], progress=progress, label="right_sole")
    report = {"fig2": str(plot_density_projections(
        sweep.kde, {f"GMM K={k}": m for k, m in zip(sweep.sizes, sweep.mixtures)}, out_dir / "fig2_talos_right_sole.png",
        f"TALOS right sole: CoM density in the sole frame ({n_fig2} samples)"))}
    report["fig2_kl"] = dict(zip(map(str, sweep.sizes), sweep.kl))
    report["fig3"] = str(plot_kl_curves([talos, solo], out_dir / "fig3_kl_curves.png"))
    scenarios = []
    for index, (label, placements) in enumerate(talos_contact_sets()):
        joint = sample_joint_contacts("talos", ContactSet(label, placements), spec.rules, joint_samples,
                                      np.random.SeedSequence([seed, 5, index]), spec.joints,
                                      processes=processes, progress=progress)
        scenarios.append((label, placements, joint.com_world))
    report["fig5"] = plot_independence(talos, scenarios, "product", out_dir / "fig5_independence_product.png")
    report["fig6"] = plot_independence(talos, scenarios, "min", out_dir / "fig6_independence_min.png")
    (out_dir / "proxy_figures.json").write_text(json.dumps(report, indent=2))
    return report
