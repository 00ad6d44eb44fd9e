"""Command line: ``python -m proxy_learning learn|figures``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .proxy import PROXY_DIR


def _learn(args: argparse.Namespace) -> int:
    from .learn import learn_proxy

    result = learn_proxy(args.robot, args.samples, args.seed, processes=args.processes,
                         max_components=args.max_components)
    path = result.proxy.save(args.out or PROXY_DIR / f"{args.robot}.yaml")
    print(f"{'effector':<16}{'samples/s':>10}{'size':>6}{'KL [nats]':>11}")
    for name, item in result.effectors.items():
        sweep = item.sweep
        print(f"{name:<16}{item.samples.samples_per_s:>10.0f}{sweep.chosen_size:>6}"
              f"{sweep.kl[sweep.sizes.index(sweep.chosen_size)]:>11.3f}")
    print(f"sampling {result.sampling_s:.1f} s, fitting {result.fit_s:.1f} s -> {path}")
    return 0


def _figures(args: argparse.Namespace) -> int:
    from .figures import make_figures

    report = make_figures(args.out, joint_samples=args.joint_samples, fig2_samples=args.fig2_samples,
                          processes=args.processes)
    for figure in ("fig2", "fig3"):
        print(f"{figure}: {report[figure]}")
    print(f"{'figure':<7}{'scenario':<12}{'offset [m]':>11}{'truth in 90%':>13}{'V90 truth':>11}{'V90 approx':>11}")
    for figure in ("fig5", "fig6"):
        for m in report[figure]:
            print(f"{figure:<7}{m['scenario']:<12}{m['mean_offset_m']:>11.3f}{m['truth_share_in_approx_90']:>13.2f}"
                  f"{m['volume_90_truth_m3']:>11.3f}{m['volume_90_approx_m3']:>11.3f}")
    print(f"-> {args.out}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    parser = argparse.ArgumentParser(prog="python -m proxy_learning", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True)
    learn = commands.add_parser("learn", help="learn config/proxies/<robot>.yaml")
    learn.add_argument("--robot", required=True, help="robot config name (config/robots/<robot>.yaml)")
    learn.add_argument("--samples", type=int, default=20000, help="accepted configurations per effector")
    learn.add_argument("--seed", type=int, default=0)
    learn.add_argument("--processes", type=int, default=None, help="sampling processes (default: all cores)")
    learn.add_argument("--max-components", type=int, default=None, help="largest mixture size tried")
    learn.add_argument("--out", type=Path, default=None, help="output YAML (default: config/proxies/<robot>.yaml)")
    learn.set_defaults(run=_learn)
    figures = commands.add_parser("figures", help="paper Fig. 2, 3, 5, 6 as PNG (+ proxy_figures.json)")
    figures.add_argument("--out", type=Path, default=Path("tests/benchmarks/results/paper"))
    figures.add_argument("--joint-samples", type=int, default=1000,
                         help="ground-truth configurations per contact set (Fig. 5, 6)")
    figures.add_argument("--fig2-samples", type=int, default=None,
                         help="right-sole samples of Fig. 2 (default: the proxy's sample count)")
    figures.add_argument("--processes", type=int, default=None)
    figures.set_defaults(run=_figures)
    args = parser.parse_args(argv)
    return args.run(args)


if __name__ == "__main__":
    sys.exit(main())
