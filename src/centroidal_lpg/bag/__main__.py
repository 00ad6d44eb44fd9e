"""``python -m centroidal_lpg.bag info|plot|replay|check|repair <bag>``.

* ``info``: topics, counts, rates, QoS, plus the run summary (solve times,
  CoM tracking, plan ids);
* ``plot``: PNGs (:mod:`.plots`: CoM path, solve-time histogram, effector
  forces beside friction use, IK tracking errors, torque ratios, joint
  positions; plan switches marked, idle time trimmed) into ``<bag>/plots/``
  or ``--out``, and prints their paths;
* ``replay``: republishes the bag with its recorded timing and QoS
  (``--rate`` speed factor, ``--topics`` subset);
* ``check``: THE verifier of a run (:mod:`.check`, bounds in
  ``config/check.yaml``): one row per check (finite values, monotonic stamps,
  linear and angular Newton-Euler of ``centroidal_reference`` and of every
  horizon knot <= 1e-6 m g [N] / m g 1 m [N m], integration between horizon
  knots, friction ratio <= 1 - margin, CoP in the sole, contacts equal to
  ``contact_sequence``, no force on a swinging effector, IK CoM <= 1 cm and
  angular momentum <= max(10 % max |L_ref|, 1 kg m^2/s), whole-body base
  rows <= 1 % m g, URDF joint limits), recomputed with numpy and Pinocchio,
  not with the code under test. Prints the worst violation with its time and
  topic; exits 1 if a bound is broken (or a ``--require``d check is n/a), 2
  if the bag is unreadable (a killed recorder's bag: ``repair`` it first;
  ``check`` still counts what a streaming read of its MCAP files finds);
* ``repair``: copies what a killed recorder left into a closed bag
  ``<bag>_repaired`` (metadata.yaml, summary, index).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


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
            sub.add_argument("--robot", default=None, help="default: the contact_sequence's robot, else talos")
            sub.add_argument("--bounds", type=Path, default=None, help="default: config/check.yaml")
            sub.add_argument("--require", nargs="*", default=[], metavar="CHECK",
                             help="checks for which n/a (topics absent) is a failure")
    args = parser.parse_args(argv)
    if args.command == "repair":
        from .repair import repair_bag

        out, count = repair_bag(args.bag)
        print(f"copied {count} messages into {out}")
        return 0
    if args.command == "check":
        from .check import CHECKS, BagData, BagUnreadable, Bounds, exit_code, format_report, run_checks
        from .reader import stream_mcap

        unknown = [name for name in args.require if name not in CHECKS]
        if unknown:
            parser.error(f"--require: unknown check(s) {', '.join(unknown)} (known: {', '.join(CHECKS)})")
        mcaps = sorted(args.bag.glob("*.mcap"))
        streamed = sum(1 for path in mcaps for _ in stream_mcap(path))
        print(f"streaming read: {streamed} messages in {len(mcaps)} MCAP file(s)")
        bounds = Bounds.from_yaml(args.bounds) if args.bounds else Bounds.from_yaml()
        try:
            bag = BagData.read(args.bag, args.robot)
            results = run_checks(bag, bounds)
        except BagUnreadable as error:
            print(f"unreadable: {error}")
            return 2
        print(f"bag {args.bag}, robot {bag.robot}, m g = {bag.weight:.2f} N")
        print(format_report(results))
        return exit_code(results, args.require)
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
