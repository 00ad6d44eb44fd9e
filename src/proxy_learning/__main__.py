"""Command line: ``python -m proxy_learning learn|figures|modes|effect``."""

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


def _modes(args: argparse.Namespace) -> int:
    import numpy as np

    from .proxy import KinematicProxy

    proxy = KinematicProxy.load(args.proxy or args.robot)
    print(f"{proxy.robot}: CoM density in each contact frame [m] "
          f"({proxy.metadata.get('sampling', {}).get('joints', 'joints uniform')})")
    print(f"{'effector':<16}{'mode (3D)':>24}{'x-marginal mode':>17}  {'mean':>24}")
    for name, gmm in proxy.effectors.items():
        x_marginal = gmm.marginal((0,))
        # 1 mm grid over ±4 standard deviations of x around the mean
        spread = 4.0 * np.sqrt(x_marginal.covariances.max())
        xs = np.arange(gmm.mean()[0] - spread, gmm.mean()[0] + spread, 1e-3)
        x_mode = xs[np.argmax(x_marginal.logpdf(xs[:, None]))]
        print(f"{name:<16}{_vector(gmm.mode()):>24}{x_mode:>17.3f}  {_vector(gmm.mean()):>24}")
    return 0


def _vector(values) -> str:
    return "(" + ", ".join(f"{v:+.3f}" for v in values) + ")"


def _effect(args: argparse.Namespace) -> int:
    import dataclasses
    import json

    from centroidal_lpg.ocp.settings import OcpSettings

    from .effect import fig11, offline_walk, ocp_proxy, receding_walk

    base = dataclasses.replace(OcpSettings.from_yaml(), compiled=args.compiled)
    report = {"proxy": str(args.proxy or "config/proxies/talos.yaml"), "rate_hz": args.rate,
              "horizon_s": args.horizon, "weights": {}}
    with ocp_proxy(args.proxy):
        for weight in args.weights:
            settings = dataclasses.replace(base, weight_proxy=weight)
            report["weights"][str(weight)] = {"receding": receding_walk(settings, rate_hz=args.rate,
                                                                        horizon_s=args.horizon),
                                              "offline": offline_walk(settings)}
        if args.fig11:
            report["fig11"] = fig11(args.fig11, base)
    print(f"proxy {report['proxy']}; flat walk, receding horizon at {args.rate:g} Hz (H = {args.horizon:g} s) / offline")
    print(f"{'w_proxy':>8}{'run':>10}{'failed':>8}{'height mean':>13}{'height min':>12}"
          f"{'x over stance sole':>20}{'x in double support':>21}")
    for weight, runs in report["weights"].items():
        for kind, run in runs.items():
            failed = run["failed_ticks"] if kind == "receding" else int(not run["converged"])
            print(f"{weight:>8}{kind:>10}{failed:>8}{run['height_m']['mean']:>13.3f}{run['height_m']['min']:>12.3f}"
                  f"{run['single_support']['mean_m'][0]:>20.3f}{run['double_support_x_m']:>21.3f}")
    if args.fig11:
        print(f"fig11: {report['fig11']}")
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=2))
    return 0


def _fig11(args: argparse.Namespace) -> int:
    from centroidal_lpg.ocp.settings import OcpSettings

    from .effect import fig11, ocp_proxy

    with ocp_proxy(args.proxy):
        print(fig11(args.out, OcpSettings.from_yaml()))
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
    modes = commands.add_parser("modes", help="mode and mean of each learned density")
    modes.add_argument("--robot", default="talos", help="committed proxy of this robot")
    modes.add_argument("--proxy", type=Path, default=None, help="a proxy YAML instead")
    modes.set_defaults(run=_modes)
    effect = commands.add_parser("effect", help="the flat walk (and Fig. 11) under a TALOS proxy")
    effect.add_argument("--proxy", type=Path, default=None, help="proxy YAML (default: config/proxies/talos.yaml)")
    effect.add_argument("--weights", type=lambda text: [float(w) for w in text.split(",")], default=[1.0, 10.0],
                        help="weight_proxy values, comma separated (the rest: config/ocp.yaml)")
    effect.add_argument("--rate", type=float, default=20.0, help="receding-horizon rate [Hz]")
    effect.add_argument("--horizon", type=float, default=2.0, help="horizon [s]")
    effect.add_argument("--compiled", action="store_true", help="compiled NLP functions (built once with gcc)")
    effect.add_argument("--fig11", type=Path, default=None, help="also draw Fig. 11 (Exp. 2) into this PNG")
    effect.add_argument("--json", type=Path, default=None, help="write the numbers here")
    effect.set_defaults(run=_effect)
    figure11 = commands.add_parser("fig11", help="paper Fig. 11 (Exp. 2, config/ocp.yaml) under a TALOS proxy")
    figure11.add_argument("--proxy", type=Path, default=None, help="proxy YAML (default: config/proxies/talos.yaml)")
    figure11.add_argument("--out", type=Path, required=True, help="PNG to write")
    figure11.set_defaults(run=_fig11)
    args = parser.parse_args(argv)
    return args.run(args)


if __name__ == "__main__":
    sys.exit(main())
