"""``python -m centroidal_lpg.bag info|plot|replay|check|repair <bag>``.

* ``info``: topics, counts, rates, QoS, plus the run summary (solve times,
  CoM tracking, plan ids);
* ``plot``: PNGs (CoM path, solve-time histogram, contact forces against
  friction limits, joint trajectories) into ``<bag>/plots/`` or ``--out``;
* ``replay``: republishes the bag with its recorded timing and QoS
  (``--rate`` speed factor, ``--topics`` subset);
* ``check``: the centroidal dynamics residual m (c'' - g) - sum f of the
  recorded references, and how many messages a streaming read of the MCAP
  files finds (also works on a bag whose recorder was killed);
* ``repair``: copies what a killed recorder left into a closed bag
  ``<bag>_repaired`` (metadata.yaml, summary, index).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m centroidal_lpg.bag", description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    for name in ("info", "plot", "replay", "check", "repair"):
        sub = commands.add_parser(name)
        sub.add_argument("bag", type=Path)
        if name == "plot":
            sub.add_argument("--out", type=Path, default=None)
        if name == "replay":
            sub.add_argument("--rate", type=float, default=1.0, help="speed factor; 0 = as fast as possible")
            sub.add_argument("--topics", nargs="*", default=None)
        if name == "check":
            sub.add_argument("--robot", default="talos")
    args = parser.parse_args(argv)
    if args.command == "repair":
        from .repair import repair_bag

        out, count = repair_bag(args.bag)
        print(f"copied {count} messages into {out}")
        return 0
    if args.command == "check":
        from .analysis import dynamics_residuals
        from .reader import read_messages, stream_mcap

        streamed = sum(1 for path in sorted(args.bag.glob("*.mcap")) for _ in stream_mcap(path))
        print(f"streaming read: {streamed} messages in {len(list(args.bag.glob('*.mcap')))} MCAP file(s)")
        if not (args.bag / "metadata.yaml").is_file():
            print("no metadata.yaml: the recorder did not close this bag (killed?)")
            return 1
        from ..robot import load_robot

        references = [m for _, m in read_messages(args.bag, ["/centroidal_reference"]).get(
            "/centroidal_reference", [])]
        residual = dynamics_residuals(references, load_robot(args.robot).mass)
        worst = float(np.abs(residual).max()) if len(residual) else 0.0
        print(f"centroidal dynamics over {len(references)} references: max |m(c''-g) - sum f| = {worst:.3e} N")
        return 0
    if args.command == "info":
        from .analysis import summarize_bag

        print(summarize_bag(args.bag).format(f"bag {args.bag}"))
        from .reader import topics

        print("QoS offered:")
        for info in topics(args.bag):
            print(f"  {info.topic:32s} {info.qos}")
        return 0
    if args.command == "plot":
        from .plots import plot_bag

        for path in plot_bag(args.bag, args.out):
            print(path)
        return 0
    from .replay import replay

    replay(args.bag, args.rate, args.topics)
    return 0


if __name__ == "__main__":
    sys.exit(main())
