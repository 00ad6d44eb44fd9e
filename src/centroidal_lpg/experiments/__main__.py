"""Command line: the paper's experiments (Sec. VI).

    python -m centroidal_lpg.experiments scenarios       # write config/scenarios/exp*.yaml, quadruped_walk.yaml
    python -m centroidal_lpg.experiments table1 [--quick]
    python -m centroidal_lpg.experiments table2 [--quick] [--n 1000] [--workers 2] [--address tcp://host:port]
    python -m centroidal_lpg.experiments summarize        # debris.json from the records so far
    python -m centroidal_lpg.experiments status           # the same table, printed only
    python -m centroidal_lpg.experiments compare-ik [--ik r3 --ik r4]  # the records' IKs on the same plans
    python -m centroidal_lpg.experiments figures [--quick]
    python -m centroidal_lpg.experiments readme           # README.md from the saved results
    python -m centroidal_lpg.experiments paper [--quick]  # all of the above + README.md

Full runs write into tests/benchmarks/results/paper/ (debris.json into
tests/benchmarks/results/); ``--quick`` runs write into
tests/benchmarks/results/paper/quick/ so they never replace the full results.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

RESULTS = Path("tests/benchmarks/results")
PAPER = RESULTS / "paper"
QUICK_DEBRIS = 5
"""Debris scenarios per set of a ``--quick`` run (~25 s each on one core: a few minutes)."""


def _out(args: argparse.Namespace) -> Path:
    out = args.out or (PAPER / "quick" if args.quick else PAPER)
    out.mkdir(parents=True, exist_ok=True)
    return out


def _debris_json(args: argparse.Namespace, out: Path) -> Path:
    """The full run's summary is tests/benchmarks/results/debris.json; others stay in their folder."""
    return RESULTS / "debris.json" if out == PAPER else out / "debris.json"


def _machine() -> dict:
    import platform

    return {"cpu_count": os.cpu_count(), "load_average": list(os.getloadavg()), "python": platform.python_version()}


def run_table1(args: argparse.Namespace, out: Path):
    from ..robot import load_robot
    from .timing import table1

    cells = table1(load_robot("talos"), repeats=args.repeats or (1 if args.quick else 3))
    rows = [c.row for c in cells]
    (out / "table1.json").write_text(json.dumps({"machine": _machine(), "rows": rows}, indent=2))
    from .report import table1_markdown

    print(table1_markdown(rows))
    return cells


def _requested(args: argparse.Namespace) -> int:
    """Debris scenarios per set the command asks for."""
    return args.n or (QUICK_DEBRIS if args.quick else 1000)


def _made(records: list[dict], config, requested: int) -> list[dict]:
    """The records of ``config`` among the first ``requested`` seeds of each set."""
    from .debris_run import matching

    return [r for r in matching(records, config) if r["seed"] < requested]


def run_table2(args: argparse.Namespace, out: Path) -> dict:
    from .debris_run import read_records, restore_records, run_debris

    count = _requested(args)
    records_path = out / "debris_records.jsonl"
    restore_records(records_path)  # a fresh clone resumes from the committed .gz
    start = time.perf_counter()
    reports = []
    run_debris(count, records_path, _debris_config(args), workers=args.workers, resume=not args.no_resume,
               address=args.address, on_report=reports.append)
    wall = time.perf_counter() - start
    print(f"debris: {wall:.0f} s; {reports[0].summary()}")
    engine = {"engine": reports[0].engine, "engine_workers": reports[0].workers, "wall_s": wall,
              "retried": reports[0].retried, "failed": [f.key for f in reports[0].failed]}
    return write_summary(args, out, count, read_records(records_path), engine)


def _debris_config(args: argparse.Namespace):
    from .debris_run import DebrisConfig, fast_config

    config = DebrisConfig(with_ik=not args.no_ik)
    return fast_config(config) if args.fast else config


def write_summary(args: argparse.Namespace, out: Path, requested: int, records: list[dict],
                  engine: dict | None = None) -> dict:
    """debris.json from the records made with this command's debris config;
    ``engine``: the run's engine fields for ``_meta`` (``engine``, ``wall_s``, ...)."""
    from .debris_run import publish_records, summarize
    from .report import table2_markdown

    config = _debris_config(args)
    made = _made(records, config, requested)
    records_path = out / "debris_records.jsonl"
    if len(made) == 2 * requested and records_path.is_file():
        # the run is complete: its records, compressed, are what gets committed
        print(f"wrote {publish_records(records_path)}")
    if records and not made:
        # e.g. records of another IK revision or OCP weights: keep the debris.json they gave, say why
        ours = config.key
        differing = sorted({name for r in records for name in set(ours) | set(r.get("config", {}))
                            if r.get("config", {}).get(name) != ours.get(name)})
        theirs = sorted({str(r.get("config", {}).get("ik")) for r in records})
        raise SystemExit(f"none of the {len(records)} records in {out / 'debris_records.jsonl'} was made with "
                         f"this code's debris config (they differ in {', '.join(differing)}; IK {config.ik}, "
                         f"theirs: IK {', '.join(theirs)}); {_debris_json(args, out)} is left as it is: "
                         "run table2 to make them")
    records = made
    summary = summarize(records, requested)
    per_set = {s: summary[s]["CWC"]["n"] for s in ("simple", "difficult")}
    spent = [sum(r.get("solve_s", 0.0) + r.get("ik_s", 0.0) for r in record["results"].values())
             for record in records]
    summary["_meta"] = {"requested_per_set": requested, "n_per_set": per_set, "machine": _machine(),
                        "workers": args.workers, "config": config.key,
                        "scenario_s_mean": float(sum(spent) / len(spent)) if spent else None,
                        "records": str(out / "debris_records.jsonl"),
                        "command": "python -m centroidal_lpg.experiments table2" + (" --quick" if args.quick else "")
                        + (f" --n {requested}" if args.n else "")
                        + (f" --workers {args.workers}" if args.workers != 2 else "")
                        + (" --fast" if args.fast else ""), **(engine or {})}
    path = _debris_json(args, out)
    path.write_text(json.dumps(summary, indent=2))
    print(table2_markdown(summary))
    print(f"wrote {path}")
    from wb_ik import IkSettings

    from .figures import plot_table2

    threshold = IkSettings.from_yaml().feasibility.com_rms_max
    print(f"wrote {plot_table2(records, out / 'table2_distributions.png', threshold)}")
    return summary


def print_status(args: argparse.Namespace, out: Path) -> None:
    """Table II of the records made with this code's debris config so far; writes nothing."""
    from .debris_run import read_records, summarize
    from .report import table2_markdown

    config, requested = _debris_config(args), _requested(args)
    made = _made(read_records(out / "debris_records.jsonl"), config, requested)
    print(table2_markdown(summarize(made, requested)))
    print(f"{len(made)} crossings of {2 * requested} (IK {config.ik})")


def print_ik_comparison(args: argparse.Namespace, out: Path) -> None:
    """The IK fingerprints of the records of this code's OCP config, on the plans all of them tracked."""
    from .debris_run import compare_ik, read_records

    comparison = compare_ik(read_records(out / "debris_records.jsonl"), _debris_config(args), args.ik or ())
    print(f"{comparison['plans']} OCP successes tracked by every IK")
    print("| IK | tracked | CoM RMS median [mm] | CoM RMS max [mm] |\n|---|---|---|---|")
    for ik, row in comparison["by_ik"].items():
        print(f"| {ik} | {row['tracked']} | {row['com_rms_median_m'] * 1e3:.2f} | {row['com_rms_max_m'] * 1e3:.2f} |")
    for set_name, seed, formulation, results in comparison["differ"]:
        print(f"differs: {set_name} {seed} {formulation}: " + ", ".join(
            f"{ik} {'tracked' if ok else 'failed'} ({rms * 1e3:.2f} mm)" for ik, (ok, rms) in results.items()))


def run_figures(args: argparse.Namespace, out: Path, cells=None) -> None:
    from ..robot import load_robot
    from ..scenario import load_scenario
    from .figures import plot_fig9, plot_fig10, plot_fig11
    from .timing import scaling, solve_scenario

    robot = load_robot("talos")
    solved = {(c.experiment, c.control): c.solution for c in cells or []}
    forces = solved.get(("exp1_long_steps", "forces")) or solve_scenario(robot, "exp1_long_steps", "forces").solution
    wrench = solved.get(("exp1_long_steps", "wrench")) or solve_scenario(robot, "exp1_long_steps", "wrench").solution
    print(plot_fig9(forces, wrench, out / "fig9_forces_vs_wrench.png"))
    phases = [int(p) for p in args.phases.split(",")] if args.phases else \
        ([3, 9, 21] if args.quick else [3, 5, 9, 15, 21, 31, 41])
    rows = scaling(robot, phases)
    (out / "fig10_scaling.json").write_text(json.dumps({"machine": _machine(), "rows": rows}, indent=2))
    print(plot_fig10(rows, out / "fig10_time_per_iteration.png"))
    with_term = solved.get(("exp2_stairs", "wrench")) or solve_scenario(robot, "exp2_stairs", "wrench").solution
    without_term = solve_scenario(robot, "exp2_stairs", "wrench", weight_proxy=0.0).solution
    (out / "fig11_solves.json").write_text(json.dumps(
        {"with_log_pdf": {"converged": with_term.converged, "cost_terms": with_term.cost_terms},
         "without_log_pdf": {"converged": without_term.converged, "cost_terms": without_term.cost_terms}}, indent=2))
    print(plot_fig11(robot, load_scenario("exp2_stairs").sequence, with_term, without_term,
                     out / "fig11_com_in_foot_frame.png"))


def run_paper(args: argparse.Namespace) -> None:
    from .debris_run import read_records
    from .report import load_json, write_readme

    out = _out(args)
    cells = run_table1(args, out)
    if args.skip_debris:
        debris = write_summary(args, out, _requested(args), read_records(out / "debris_records.jsonl"))
    else:
        debris = run_table2(args, out)
    run_figures(args, out, cells)
    notes = [f"Run: `python -m centroidal_lpg.experiments paper{' --quick' if args.quick else ''}` "
             f"on {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, load average "
             f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores."]
    print(write_readme(out, [c.row for c in cells], debris or load_json(_debris_json(args, out)), notes))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m centroidal_lpg.experiments", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("command", choices=["scenarios", "table1", "table2", "summarize", "status", "compare-ik",
                                                        "figures", "readme", "paper"])
    parser.add_argument("--quick", action="store_true", help=f"reduced run ({QUICK_DEBRIS} debris per set, fewer repeats)")
    parser.add_argument("--n", type=int, default=None, help=f"debris scenarios per set (default 1000, quick {QUICK_DEBRIS})")
    parser.add_argument("--workers", type=int, default=2,
                        help="debris: local Dask worker processes (0: serially in this process)")
    parser.add_argument("--address", default=None,
                        help="debris: a Dask scheduler, tcp://host:port, instead of a local cluster")
    parser.add_argument("--no-ik", action="store_true", help="debris: centroidal only")
    parser.add_argument("--fast", action="store_true", help="debris: the fast solver path (fatrop, compiled, "
                        "ipopt fallback; debris_run.fast_config), records of their own")
    parser.add_argument("--no-resume", action="store_true", help="debris: start the records file afresh")
    parser.add_argument("--skip-debris", action="store_true", help="paper: summarize the debris records so far")
    parser.add_argument("--ik", action="append", help="compare-ik: an IK fingerprint prefix to compare "
                        "(e.g. r3; repeat it; default all)")
    parser.add_argument("--out", type=Path, default=None, help="output folder")
    parser.add_argument("--repeats", type=int, default=None, help="Table I: timed solves per cell (default 3, quick 1)")
    parser.add_argument("--phases", default=None, help="Fig. 10: phase counts, e.g. 3,9,21,41")
    args = parser.parse_args(argv)
    if args.command == "scenarios":
        from .scenarios import write_scenarios

        for path in write_scenarios():
            print(path)
        return 0
    out = _out(args)
    if args.command == "table1":
        run_table1(args, out)
    elif args.command == "table2":
        run_table2(args, out)
    elif args.command == "summarize":
        from .debris_run import read_records

        write_summary(args, out, _requested(args), read_records(out / "debris_records.jsonl"))
    elif args.command == "status":
        print_status(args, out)
    elif args.command == "compare-ik":
        print_ik_comparison(args, out)
    elif args.command == "figures":
        run_figures(args, out)
    elif args.command == "readme":
        from .report import load_json, write_readme

        table = load_json(out / "table1.json")
        load = table["machine"]["load_average"][0] if table else float("nan")
        print(write_readme(out, table["rows"] if table else None, load_json(_debris_json(args, out)),
                           [f"README regenerated by `python -m centroidal_lpg.experiments readme` on "
                            f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())} from the saved results: "
                            f"table1.json (load average {load:.1f} when it was written), the fig*.png files "
                            f"and the debris summary."]))
    else:
        run_paper(args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
