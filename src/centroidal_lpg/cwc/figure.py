"""Fig. 8 analogue: the L_dot = 0, c_ddot_z = 0 cross-section of the exact,
linear and quadratic CWCs of TALOS with 2, 3 and 4 contacts.

    python -m centroidal_lpg.cwc.figure --out tests/benchmarks/results/paper/fig8_cwc.png

Prints, per stance and alpha, the fraction of the cone's sampled boundary
inside the exact CWC and its volume relative to the exact CWC (6D, and on
the plotted section), and writes them next to the PNG as JSON.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import asdict
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .analysis import AlphaRow, Section, alpha_rows, cross_section  # noqa: E402
from .examples import talos_stance  # noqa: E402
from .exact import ExactCwc  # noqa: E402
from .linear import linear_cwc_from_rays  # noqa: E402
from .quadratic import build_quadratic_cwc_from_contacts  # noqa: E402
from .rays import wrench_rays  # noqa: E402

ALPHAS = (1.0, 0.5, 0.3, 0.2)
"""Scalings drawn, as in the paper's Fig. 8."""

COLOURS = {1.0: "tab:red", 0.5: "tab:orange", 0.3: "tab:green", 0.2: "tab:blue"}


def analyse_stance(contacts: int, directions: int, boundary_samples: int, volume_samples: int, seed: int,
                   progress: bool) -> tuple[str, Section, list[AlphaRow], float]:
    """Section and alpha rows of one TALOS stance; also returns its mass [kg]."""
    stance = talos_stance(contacts)
    cone = build_quadratic_cwc_from_contacts(stance.contacts)
    exact = ExactCwc(stance.contacts)
    linear = linear_cwc_from_rays(wrench_rays(stance.contacts), stance.contacts.reference_point)
    section = cross_section(cone, exact, linear, stance.gravity_wrench, ALPHAS, directions, progress)
    rows = alpha_rows(cone, exact, section, ALPHAS, boundary_samples, volume_samples, seed, progress)
    return stance.name, section, rows, stance.mass


def draw(results, out: Path) -> None:
    """One panel per stance, in CoM acceleration units [m/s^2]."""
    figure, axes = plt.subplots(1, len(results), figsize=(6.0 * len(results), 7.4))
    for axis, (name, section, rows, mass) in zip(np.atleast_1d(axes), results):
        exact = section.polygon(section.exact) / mass
        axis.fill(exact[:, 0], exact[:, 1], color="0.85", zorder=0)
        closed = np.vstack([exact, exact[:1]])
        axis.plot(closed[:, 0], closed[:, 1], "k-", lw=1.0, label="exact CWC (SOCP)")
        linear = section.polygon(section.linear) / mass
        linear = np.vstack([linear, linear[:1]])
        axis.plot(linear[:, 0], linear[:, 1], "k--", lw=1.0, label="linear CWC (DD)")
        for row in rows:
            ellipse = section.polygon(section.quadratic[row.alpha]) / mass
            ellipse = np.vstack([ellipse, ellipse[:1]])
            axis.plot(ellipse[:, 0], ellipse[:, 1], color=COLOURS[row.alpha], lw=1.4,
                      label=f"α={row.alpha:g}: in {row.inside_fraction:.0%}, vol {row.volume_ratio:.2g}"
                            f" | 2D: in {row.section_inside_fraction:.0%}, area {row.section_area_ratio:.2f}")
        axis.set_title(name)
        axis.set_xlabel("c̈_x [m/s²]")
        axis.set_ylabel("c̈_y [m/s²]")
        axis.set_aspect("equal", adjustable="datalim")
        axis.grid(alpha=0.3)
        axis.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.1))
    figure.suptitle("CWC cross-section L̇ = 0, c̈_z = 0 (TALOS, μ = 0.3); 'in' = boundary inside exact, "
                    "'vol' = volume / exact (6D)", fontsize=9)
    figure.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(out, dpi=130)
    plt.close(figure)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=Path("tests/benchmarks/results/paper/fig8_cwc.png"))
    parser.add_argument("--directions", type=int, default=240, help="fan size of the section")
    parser.add_argument("--boundary-samples", type=int, default=200, help="6D boundary wrenches per alpha")
    parser.add_argument("--volume-samples", type=int, default=1000, help="Monte Carlo samples of the exact volume")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    results = [analyse_stance(n, args.directions, args.boundary_samples, args.volume_samples, args.seed, True)
               for n in (2, 3, 4)]
    draw(results, args.out)
    table = []
    print(f"{'stance':34s} {'alpha':>5s} {'inside':>7s} {'volume':>9s} {'2D inside':>9s} {'2D area':>8s}")
    for name, _, rows, _ in results:
        for row in rows:
            print(f"{name:34s} {row.alpha:5.2f} {row.inside_fraction:7.1%} {row.volume_ratio:9.3g} "
                  f"{row.section_inside_fraction:9.1%} {row.section_area_ratio:8.2f}")
            table.append({"stance": name, **asdict(row)})
    args.out.with_suffix(".json").write_text(json.dumps({"seed": args.seed, "rows": table}, indent=1))
    print(f"wrote {args.out} and {args.out.with_suffix('.json')}")


if __name__ == "__main__":
    main()
