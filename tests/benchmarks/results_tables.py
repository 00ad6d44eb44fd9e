"""Results tables generated from ``tests/benchmarks/results/*.json``.

``python tests/benchmarks/results_tables.py`` writes ``docs/results.md`` (one
table per benchmark, each with its command, machine and date as the JSON
records them) and the headline table between the ``results:begin`` /
``results:end`` markers of ``README.md``. ``--check`` writes nothing and exits
1 when either file differs from what the JSONs give (``make test`` runs this
through ``tests/test_results_tables.py``).

Nothing here measures: every number is read from a JSON that a benchmark
wrote. A benchmark that does not record its date or machine is shown as such.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "tests" / "benchmarks" / "results"
RESULTS_MD = ROOT / "docs" / "results.md"
README = ROOT / "README.md"
BEGIN, END = "<!-- results:begin -->", "<!-- results:end -->"


@dataclass
class Table:
    """One generated table and where its numbers come from."""

    title: str
    source: str
    """JSON file name under tests/benchmarks/results/."""
    command: str
    header: list[str]
    rows: list[list[str]]
    notes: list[str] = field(default_factory=list)


def _load(name: str) -> dict[str, Any]:
    return json.loads((RESULTS / name).read_text())


def _ms(seconds: float, digits: int = 1) -> str:
    """Seconds as milliseconds [ms]."""
    return f"{seconds * 1e3:.{digits}f}"


def _mm(metres: float, digits: int = 2) -> str:
    """Metres as millimetres [mm]."""
    return f"{metres * 1e3:.{digits}f}"


def _pct(share: float) -> str:
    """A share in [0, 1] as a percentage."""
    return f"{share * 100:.1f} %"


def machine_of(data: dict[str, Any]) -> str:
    """The machine as the JSON records it (CPU count, platform, Python, load average)."""
    machine = data.get("machine", data.get("_meta", {}).get("machine"))
    parts: list[str] = []
    if isinstance(machine, str):
        parts.append(machine)
    elif isinstance(machine, dict):
        cpus = machine.get("cpus", machine.get("cpu_count"))
        if cpus is not None:
            parts.append(f"{cpus} CPUs")
        for key in ("platform", "processor"):
            if key in machine:
                parts.append(str(machine[key]))
        if "python" in machine:
            parts.append(f"Python {machine['python']}")
        load = next((machine[k] for k in ("load_average", "load_average_start", "load_average_1min",
                                          "load_average_1min_at_start") if k in machine), None)
        if load is not None:
            first = load[0] if isinstance(load, list) else load
            parts.append(f"load average {first:.1f} at the start")
    for key, label in (("python", "Python"), ("load_average_1min", "load average")):
        if key in data and not isinstance(machine, dict):
            value = data[key]
            parts.append(f"{label} {value:.1f}" if isinstance(value, float) else f"{label} {value}")
    if "load_average" in data and machine is None:
        parts.append(f"load average {data['load_average'][0]:.1f} at the start")
    return ", ".join(parts) if parts else "not recorded in the JSON"


def date_of(data: dict[str, Any]) -> str:
    """The run's date as the JSON records it."""
    date = data.get("date", data.get("_meta", {}).get("date"))
    return str(date) if date else "not recorded in the JSON (its last commit dates it)"


def ocp_table() -> Table:
    data = _load("ocp.json")
    names = {"flat_walk": "flat walk", "exp1_long_steps": "Exp. 1, 0.9 m strides",
             "exp2_stairs": "Exp. 2, stairs", "exp3_handrail": "Exp. 3, stairs + handrail"}
    rows = []
    for r in data["table1"]:
        paper = (f"{r['paper_total_s']:g} s, {r['paper_iterations']} it, "
                 f"{_ms(r['paper_per_iteration_s'], 0)} ms" if "paper_total_s" in r else "–")
        ratio = f"{r['speedup_vs_paper']:.0f}×" if "speedup_vs_paper" in r else ""
        rows.append([f"{names.get(r['experiment'], r['experiment'])}, {r['motion_s']:.1f} s",
                     r["control"], f"{r['total_s']:.3f}", str(r["iterations"]),
                     _ms(r["per_iteration_s"]), f"{r['interpreted_total_s']:.3f}",
                     "yes" if r["converged"] else "no", paper, ratio])
    base = data["baseline"]
    scaling = ", ".join(f"{s['phases']} phases {_ms(s['per_iteration_s'], 2)} ms"
                        for s in data["scaling"])
    return Table(
        "Centroidal OCP (Table I)", "ocp.json", "python tests/benchmarks/bench_ocp.py",
        ["motion", "control", "solve [s]", "iterations", "per iteration [ms]", "interpreted [s]",
         "converged", "paper", "ratio"], rows,
        [f"Against CasADi Opti + IPOPT on a trapezoidal collocation of the same problem "
         f"({base['scenario']}): {base['ours_s']:.3f} s vs {base['baseline_s']:.2f} s, "
         f"{base['ratio']:.0f}× faster, CoM RMS difference {_mm(base['com_rms_difference_m'], 1)} mm.",
         f"Time per iteration against the number of phases: {scaling}."])


def horizon_table() -> Table:
    data = _load("ocp.json")
    rows = []
    for key, label in (("horizon", "compiled"), ("horizon_interpreted", "interpreted")):
        h = data[key]
        own, probe = h["solver_own"], h["machine_probe"]
        rows.append([label, str(h["ticks"]), f"{_ms(h['median_s'])} / {_ms(h['p99_s'])}",
                     f"{_ms(own['median_s'])} / {_ms(own['p99_s'])}",
                     f"{_ms(probe['p99_s'])} ({probe['ticks_over_10ms']})",
                     f"{h['median_iterations']:g}", str(h["fallbacks"])])
    h = data["horizon"]
    parts = h["parts_median_s"]
    return Table(
        "Receding horizon (2 s horizon, 20 intervals, a tick every 10 ms)", "ocp.json",
        "python tests/benchmarks/bench_ocp.py --horizon-only",
        ["build", "ticks", "real time median / p99 [ms]", "solver's own median / p99 [ms]",
         "4 ms fixed work p99 [ms] (ticks > 10 ms)", "iterations (median)", "fallbacks"], rows,
        [f"Per tick (medians, compiled): solver {_ms(parts['solver_s'])} ms, parameters "
         f"{_ms(parts['parameters_s'], 2)} ms, trajectory and force distribution "
         f"{_ms(parts['trajectory_s'])} ms; hypervisor steal {_pct(h['steal_share'])}.",
         "Targets: solver median ≤ 5 ms, p99 ≤ 10 ms. The fixed 4 ms workload, timed in the same "
         "run, measures the machine's own stalls (docs/ocp.md)."])


def cwc_table() -> Table:
    data = _load("cwc.json")
    rows = [[b["stance"], str(b["points"]), str(b["rays"]), _ms(b["build_s"], 2),
             _ms(b["dd_s"], 0), str(b["dd_inequalities"])] for b in data["build"]]
    target = data["target"]
    return Table(
        "Centroidal wrench cone", "cwc.json", data["command"],
        ["stance", "points", "rays", "quadratic CWC build [ms]", "exact (double description) [ms]",
         "facets"], rows,
        [f"Target: two feet built in ≤ {_ms(target['build_s_two_contacts'], 0)} ms "
         f"({'met' if target['met'] else 'missed'}); medians of {data['repeats']} builds."])


def distribution_table() -> Table:
    data = _load("distribution.json")
    rows = [[r["contact_set"], str(r["points"]), str(r["wrenches"]),
             f"{r['converged']} / {r['wrenches']}", str(r["max_steps"]),
             f"{r['native_s'] * 1e6:.0f}", f"{r['casadi_call_s'] * 1e6:.0f}",
             f"{r['socp_s'] * 1e6:.0f}", f"{r['max_force_difference_to_socp']:.1e}"]
            for r in data["rows"]]
    return Table(
        "Force distribution (dual Newton)", "distribution.json",
        "python tests/benchmarks/bench_distribution.py",
        ["contact set", "points", "wrenches", "converged", "max Newton steps", "compiled [µs]",
         "through CasADi [µs]", "Clarabel SOCP [µs]", "max force difference to the SOCP [N]"], rows)


def proxy_table() -> Table:
    data = _load("proxy.json")
    rows = []
    for robot, r in data["robots"].items():
        evals = list(r["logp_eval_s"].values())
        rows.append([robot, str(r["samples_per_effector"]), f"{r['ms_per_configuration_per_core']:.1f}",
                     f"{r['fit_s']:.0f}", f"{min(evals) * 1e9:.0f}-{max(evals) * 1e9:.0f}",
                     ", ".join(f"{k} {v}" for k, v in r["chosen_size"].items()),
                     "yes" if r["reproduces_committed_proxy"] else "no"])
    return Table(
        "Kinematic proxy", "proxy.json", data["command"],
        ["robot", "samples per effector", "sampling [ms per configuration per core]", "fit [s]",
         "log p, compiled [ns]", "GMM sizes (KL)", "reproduces config/proxies/"], rows,
        ["Targets: log p ≤ 1 µs; fit ≤ 60 s and sampling 1-5 ms per configuration, which depend on "
         "the machine's load (docs/proxy.md)."])


def ik_table() -> Table:
    data = _load("ik.json")
    rows = []
    for robot, r in data["robots"].items():
        for t in r["tracking"]:
            rows.append([robot, t["scenario"], _mm(t["com_rms_m"]), _mm(t["com_max_m"]),
                         _mm(t["contact_drift_m"], 3), f"{t['torque_ratio_max']:.2f}",
                         "yes" if t["success"] else "no"])
    steps = "; ".join(f"{robot} {_ms(r['step_median_s'], 2)} ms median, {_ms(r['step_p99_s'], 2)} ms "
                      f"p99 over {r['steps_timed']} steps" for robot, r in data["robots"].items())
    return Table(
        "Whole-body IK", "ik.json", "python tests/benchmarks/bench_ik.py",
        ["robot", "plan", "CoM RMS [mm]", "CoM max [mm]", "contact drift [mm]",
         "torque / effort limit (max)", "feasible"], rows,
        [f"One IK step: {steps} (target ≤ {_ms(data['target_step_s'], 1)} ms).",
         "Feasible needs the torques within the effort limits too (docs/ik.md)."])


def closed_loop_table() -> Table:
    data = _load("closed_loop.json")
    rows = [[p["direction"].replace("_", " "), f"{p['closed_loop_max_impulse_Ns']:g}",
             f"{p['open_loop_max_impulse_Ns']:g}", f"{p['resolution_Ns']:g}"] for p in data["push"]]
    walk = data["walk"]
    return Table(
        "Closed loop in MuJoCo: largest single-support push survived", "closed_loop.json",
        "python tests/benchmarks/bench_closed_loop.py",
        ["direction", "closed loop [N s]", "open loop [N s]", "resolution [N s]"], rows,
        [f"The {walk['scenario']} walk at {data['physics_rate_hz']:g} Hz: "
         f"{'completed' if walk['completed'] else 'fell'}, CoM within {_mm(walk['max_com_error_m'], 1)} mm "
         f"of the plan, foot slip ≤ {_mm(walk['max_foot_slip_m'], 1)} mm, controller "
         f"{data['controller_ms_per_step']:.2f} ms per step, real-time factor {data['realtime_factor']:.2f}."])


def debris_table() -> Table:
    data = _load("debris.json")
    meta = data["_meta"]
    paper = {"simple": ("89.2", "63.8"), "difficult": ("67.8", "42.9")}
    rows = []
    for name in ("simple", "difficult"):
        s = data[name]
        forms = ("FWC", "CWC", "LWC")
        rows.append([f"{name} ({s['FWC']['n']})",
                     " / ".join(_pct(s[f]["ocp_success"]) for f in forms),
                     " / ".join(f"{p} %" for p in paper[name]),
                     " / ".join(_pct(s[f]["ik_success_given_ocp"]) for f in forms),
                     " / ".join(f"{s[f]['solve_s']['median']:.1f}" for f in forms)])
    cfg = meta["config"]
    return Table(
        "Debris crossings (Table II)", "debris.json", meta["command"],
        ["set", "OCP success FWC / CWC / LWC", "paper CWC / LWC",
         "IK success of the OCP successes FWC / CWC / LWC", "solve medians FWC / CWC / LWC [s]"],
        rows,
        [f"{cfg['solver']} at tolerance {cfg['tolerance']:g}, α {cfg['cwc_alpha']}, OCP weights "
         f"proxy {cfg['weight_proxy']:g} and ||L/m||² {cfg['weight_angular_momentum']:g}, IK "
         f"{cfg['ik']} at {1 / cfg['ik_dt']:.0f} Hz; {meta['scenario_s_mean']:.0f} s of CPU per "
         f"crossing. Records: {Path(meta['records']).name} (docs/experiments.md)."])


def serve_table() -> Table:
    data = _load("serve.json")
    row = [f"{data['minutes']:.0f}", str(data["plans_sent"]), str(data["plans_answered"]),
           str(len(data["plans_answered_more_than_once"])), str(data["node_deaths"]),
           f"{data['tick_hz']:.1f}", f"{_ms(data['solve_p50_s'])} / {_ms(data['solve_p99_s'])}",
           f"{_ms(data['answer_latency_p50_s'], 0)} / {_ms(data['answer_latency_max_s'], 0)}",
           _pct(data["rss_growth"])]
    return Table(
        "`make serve` soak", "serve.json", "python tests/benchmarks/bench_serve.py",
        ["minutes", "plans sent", "answered", "answered twice", "node deaths", "lpg ticks [Hz]",
         "solve p50 / p99 [ms]", "answer latency p50 / max [ms]", "memory growth"], [row])


def forces_mpc_table() -> Table:
    data = _load("forces_mpc.json")
    rows = []
    for scenario, s in data["scenarios"].items():
        for control in ("wrench", "forces"):
            c = s[control]
            rows.append([scenario, control, str(c["ticks"]), f"{c['converged_percent']:.2f} %",
                         f"{c['solve_p50_ms']:.1f} / {c['solve_p99_ms']:.0f}",
                         f"{c['iterations_p50']:g} / {c['iterations_p99']:.0f}"])
    return Table(
        "Receding horizon, forces against wrench", "forces_mpc.json",
        f"python tests/benchmarks/{data['command']}",
        ["scenario", "control", "ticks", "converged", "solve p50 / p99 [ms]",
         "iterations p50 / p99"], rows)


def plan_quality_table() -> Table:
    data = _load("plan_quality.json")
    rows = []
    for variant, scenarios in data.items():
        for scenario, s in scenarios.items():
            rows.append([variant, scenario, str(s["ticks"]), f"{s['friction_ratio_max']:.3f}",
                         f"{s['L_all_max']:.2f}", _mm(s["final"]["com_offset_m"], 3),
                         f"{s['solve_median_ms']:.1f} / {s['solve_p99_ms']:.0f}", str(s["fallbacks"])])
    return Table(
        "Plan quality of the receding horizon", "plan_quality.json",
        "python tests/benchmarks/bench_plan_quality.py",
        ["OCP settings", "scenario", "ticks", "friction use (max)", "‖L‖ max [kg m²/s]",
         "final CoM offset [mm]", "solve median / p99 [ms]", "fallbacks"], rows)


def durations_table() -> Table:
    data = _load("durations.json")
    rows = [[r["control"], r["variant"], str(r["iterations"]), f"{r['cost']:.2f}",
             f"{r['motion_s']:.2f}", f"{r['solve_s']:.2f}"] for r in data["rows"]]
    low, high = data["bounds"]
    return Table(
        f"Optimised phase durations ({data['scenario']}, bounds {low:g}-{high:g} × nominal)",
        "durations.json", "python tests/benchmarks/bench_durations.py",
        ["control", "durations", "iterations", "cost", "motion [s]", "solve [s]"], rows)


def viz_table() -> Table:
    data = _load("viz.json")
    rows = [[name, f"{value:g}" if value >= 100 else f"{value:.2f}"]
            for name, value in data["results"].items()]
    return Table(
        f"Visualisation ({data['frames']} frames, {data['duration_s']:g} s of motion)", "viz.json",
        data["command"], ["quantity", "value"], rows)


TABLES: tuple[Callable[[], Table], ...] = (
    ocp_table, horizon_table, cwc_table, distribution_table, proxy_table, ik_table,
    closed_loop_table, debris_table, serve_table, forces_mpc_table, plan_quality_table,
    durations_table, viz_table)


def _markdown(header: list[str], rows: list[list[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return lines


def results_markdown() -> str:
    """The whole of docs/results.md."""
    lines = [
        "# Results", "",
        "Generated by `python tests/benchmarks/results_tables.py` from",
        "`tests/benchmarks/results/*.json`; do not edit by hand (a test compares it",
        "with the JSONs). Each table names the command that wrote its JSON, and the",
        "machine and date as that JSON records them. The machine is a shared 2-core",
        "virtual machine: times move with its other jobs (docs/ocp.md).", ""]
    for make in TABLES:
        table = make()
        data = _load(table.source)
        lines += [f"## {table.title}", "",
                  f"Command: `{table.command}` → `tests/benchmarks/results/{table.source}`.  ",
                  f"Machine: {machine_of(data)}.  ", f"Date: {date_of(data)}.", ""]
        lines += _markdown(table.header, table.rows)
        lines += [""] + [note + "\n" for note in table.notes]
    return "\n".join(lines).rstrip() + "\n"


def headline_markdown() -> str:
    """The README's headline table: one line per topic, the details in docs/results.md."""
    ocp = _load("ocp.json")
    exp1 = next(r for r in ocp["table1"] if r["experiment"] == "exp1_long_steps" and r["control"] == "wrench")
    ratios = [r["speedup_vs_paper"] for r in ocp["table1"] if "speedup_vs_paper" in r]
    h = ocp["horizon"]
    cwc = _load("cwc.json")["build"][0]
    ik = _load("ik.json")["robots"]["talos"]
    lpg_rms = [t["com_rms_m"] for t in ik["tracking"] if t["reference"] == "lpg"]
    proxy = _load("proxy.json")["robots"]["talos"]["logp_eval_s"].values()
    debris = _load("debris.json")
    push = {p["direction"]: p for p in _load("closed_loop.json")["push"]}
    serve = _load("serve.json")
    rows = [
        ["centroidal OCP, Exp. 1 (wrench)",
         f"{_ms(exp1['total_s'], 0)} ms, {exp1['iterations']} iterations",
         f"{exp1['paper_total_s']:g} s; {min(ratios):.0f}-{max(ratios):.0f}× faster on the paper's rows"],
        ["receding horizon tick (compiled)",
         f"solver {_ms(h['solver_own']['median_s'])} / {_ms(h['solver_own']['p99_s'])} ms, "
         f"real time {_ms(h['median_s'])} / {_ms(h['p99_s'])} ms (median / p99)",
         "target 5 / 10 ms"],
        ["quadratic CWC, two feet", f"{_ms(cwc['build_s'], 2)} ms", "target ≤ 5 ms"],
        ["proxy log p (compiled)", f"{min(proxy) * 1e9:.0f}-{max(proxy) * 1e9:.0f} ns", "target ≤ 1 µs"],
        ["whole-body IK step (TALOS)", f"{_ms(ik['step_median_s'], 2)} ms median", "target ≤ 0.5 ms"],
        ["IK CoM tracking of the OCP plans",
         f"{_mm(min(lpg_rms))}-{_mm(max(lpg_rms))} mm RMS", "–"],
        ["Table II, CWC OCP success (simple / difficult)",
         f"{_pct(debris['simple']['CWC']['ocp_success'])} / {_pct(debris['difficult']['CWC']['ocp_success'])}",
         "paper 89.2 / 67.8 %"],
        ["Table II, IK success of the OCP successes",
         f"{_pct(min(debris[s][f]['ik_success_given_ocp'] for s in ('simple', 'difficult') for f in ('FWC', 'CWC', 'LWC')))} or more in each of the 6 cells",
         "target 100 %"],
        ["MuJoCo closed loop, forward push survived",
         f"{push['sagittal_forward']['closed_loop_max_impulse_Ns']:g} N s "
         f"(open loop {push['sagittal_forward']['open_loop_max_impulse_Ns']:g})", "–"],
        [f"`make serve` soak, {serve['minutes']:.0f} min",
         f"{serve['plans_answered']} of {serve['plans_sent']} plans answered once, "
         f"{serve['node_deaths']} node deaths", "–"],
    ]
    return "\n".join(_markdown(["what", "measured", "paper / target"], rows)) + "\n"


def readme_with_headline(readme: str) -> str:
    """README text with the block between the markers replaced by the headline table."""
    head, sep, rest = readme.partition(BEGIN)
    if not sep or END not in rest:
        raise ValueError(f"README.md has no {BEGIN} ... {END} block")
    return head + BEGIN + "\n" + headline_markdown() + END + rest.partition(END)[2]


def main(argv: list[str] | None = None) -> int:
    """Write docs/results.md and README's headline table, or check them (``--check``)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="exit 1 if a file is out of date")
    args = parser.parse_args(argv)
    wanted = {RESULTS_MD: results_markdown(), README: readme_with_headline(README.read_text())}
    stale = [path for path, text in wanted.items() if not path.is_file() or path.read_text() != text]
    if args.check:
        for path in stale:
            print(f"{path.relative_to(ROOT)} is out of date: run python tests/benchmarks/results_tables.py")
        return 1 if stale else 0
    for path in stale:
        path.write_text(wanted[path])
        print(f"wrote {path.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
