"""Centroidal OCP benchmark: paper Table I, Fig. 10 scaling, receding horizon,
and a side-by-side against CasADi Opti + IPOPT on a direct collocation.

Run: python tests/benchmarks/bench_ocp.py [--quick]
Writes tests/benchmarks/results/ocp.json and prints the tables.
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import platform
import resource
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import casadi as ca  # noqa: E402
import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

from centroidal_lpg.contacts import ContactPatch, ContactSequence, Step, expand_steps  # noqa: E402
from centroidal_lpg.dynamics import G0, GRAVITY  # noqa: E402
from centroidal_lpg.mpc import RecedingHorizon  # noqa: E402
from centroidal_lpg.ocp import CentroidalOcp, OcpSettings, initial_state  # noqa: E402
from centroidal_lpg.robot import load_robot  # noqa: E402
from centroidal_lpg.scenario import load_scenario, scenario_path  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results" / "ocp.json"
PAPER_TABLE1 = {("exp1_long_steps", "wrench"): (1.23, 22, 0.056), ("exp1_long_steps", "forces"): (3.89, 40, 0.097),
                ("exp2_stairs", "wrench"): (8.0, 42, 0.19), ("exp3_handrail", "wrench"): (10.0, 15, 0.66)}


def intervals_for(sequence: ContactSequence, per_second: float = 10.0) -> int:
    """Shooting intervals for a whole sequence: ~per_second, >= 2 per phase."""
    return max(int(round(per_second * (sequence.duration + 0.2))), 2 * len(sequence.phases) + 2)


def walk(steps: int, stride: float = 0.25) -> ContactSequence:
    """A flat walk of ``steps`` steps (2 * steps + 1 phases)."""
    left = ContactPatch("left_sole", np.array([0.0, 0.085, 0.0]), friction_coefficient=0.3)
    right = ContactPatch("right_sole", np.array([0.0, -0.085, 0.0]), friction_coefficient=0.3)
    moves = []
    for i in range(steps):
        name, y = ("right_sole", -0.085) if i % 2 == 0 else ("left_sole", 0.085)
        x = stride * (i + 1) / 2 if i < steps - 1 else stride * i / 2
        moves.append(Step(name, ContactPatch(name, np.array([x, y, 0.0]), friction_coefficient=0.3), 0.8, 0.2))
    return expand_steps("talos", [left, right], moves, 0.5, 0.5)


def solve_timed(ocp: CentroidalOcp, sequence: ContactSequence, repeats: int) -> dict:
    """Median over ``repeats`` cold solves (the first one warms caches)."""
    ocp.solve(sequence)
    times, solver_times, solution = [], [], None
    for _ in range(repeats):
        solution = ocp.solve(sequence)
        times.append(solution.solve_time_s)
        solver_times.append(solution.timings["solver_s"])
    total = float(np.median(times))
    return {"total_s": total, "solver_s": float(np.median(solver_times)), "iterations": solution.iterations,
            "converged": solution.converged, "per_iteration_s": total / max(solution.iterations, 1),
            "max_gap": solution.max_gap}


def table1(robot, repeats: int) -> list[dict]:
    """Each row compiled (the reported numbers) and interpreted (SX virtual
    machine), measured back to back."""
    rows = []
    cases = [("flat_walk", "wrench"), ("flat_walk", "forces")] + list(PAPER_TABLE1)
    for name, control in tqdm(cases, desc="Table I"):
        if not scenario_path(name).is_file():
            continue
        sequence = load_scenario(name).sequence
        # only the effectors the scenario uses: the point-force problem has no variables for idle hands
        effectors = sequence.effectors
        interpreted = CentroidalOcp(robot, OcpSettings(control=control), intervals_for(sequence), effectors)
        baseline = solve_timed(interpreted, sequence, repeats)
        ocp = CentroidalOcp(robot, OcpSettings(control=control, compiled=True), intervals_for(sequence), effectors)
        row = {"experiment": name, "control": control, "motion_s": sequence.duration,
               "intervals": ocp.intervals, "build_s": ocp.build_time_s, **solve_timed(ocp, sequence, repeats),
               "interpreted_total_s": baseline["total_s"], "interpreted_iterations": baseline["iterations"]}
        row["per_iteration_per_motion_s"] = row["per_iteration_s"] / sequence.duration
        paper = PAPER_TABLE1.get((name, control))
        if paper:
            row["paper_total_s"], row["paper_iterations"], row["paper_per_iteration_s"] = paper
            row["speedup_vs_paper"] = paper[0] / row["total_s"]
        rows.append(row)
    return rows


def scaling(robot, phase_counts: list[int]) -> list[dict]:
    rows = []
    for phases in tqdm(phase_counts, desc="Fig. 10 scaling"):
        sequence = walk(max((phases - 1) // 2, 1))
        ocp = CentroidalOcp(robot, OcpSettings(control="wrench", compiled=True), 3 * len(sequence.phases) + 2,
                            sequence.effectors)
        result = solve_timed(ocp, sequence, 3)
        rows.append({"phases": len(sequence.phases), "intervals": ocp.intervals, **result})
    return rows


def steal_seconds() -> float | None:
    """CPU time the hypervisor gave to other guests so far, all cores [s]
    (Linux ``/proc/stat``; None elsewhere): stalls no code of ours can avoid."""
    try:
        fields = Path("/proc/stat").read_text().split("\n", 1)[0].split()
        return int(fields[8]) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return None


class MachineProbe:
    """A fixed, deterministic CPU workload of about ``target_s`` [s], timed
    between ticks: what the machine alone does to a job of a tick's length.
    Its calibration takes the fastest of a few runs, so a probe that was
    stalled at calibration cannot shorten every later one."""

    def __init__(self, target_s: float = 4e-3, seed: int = 0) -> None:
        self.target_s = target_s
        self._matrix = np.random.default_rng(seed).standard_normal((60, 60)) / 60.0
        fastest = min(self._timed(1) for _ in range(20))
        self.repeats = max(1, int(round(target_s / fastest)))

    def _timed(self, repeats: int) -> float:
        start = time.perf_counter()
        for _ in range(repeats):
            x = self._matrix
            for _ in range(60):
                x = np.tanh(self._matrix @ x)
        return time.perf_counter() - start

    def __call__(self) -> float:
        """Wall time of one run of the workload [s]."""
        return self._timed(self.repeats)


def time_percentiles(values: list[float]) -> dict:
    """Median, p90, p99 and max [s] of a list of times [s], and how many are over 10 ms."""
    array = np.asarray(values)
    return {"median_s": float(np.median(array)), "p90_s": float(np.percentile(array, 90)),
            "p99_s": float(np.percentile(array, 99)), "max_s": float(np.max(array)),
            "ticks_over_10ms": int(np.sum(array > 10e-3))}


def horizon(robot, horizon_s: float, tick_s: float, compiled: bool = True, walks: int = 3) -> dict:
    """Ticks every ``tick_s`` over ``walks`` successive flat walks (a new plan
    each, as a node receives them); per tick, the solve's wall time and its
    parts.

    Each tick is then solved a second time from the same state (a shallow
    copy of the horizon taken before the tick: the same x0, grid and warm
    start, so the same iterations), and a fixed workload runs (``MachineProbe``).
    The faster of the two solves is the solver's own time: a stall of the
    machine seldom hits both. The probe's spread is the machine's."""
    sequence = load_scenario("flat_walk").sequence
    mpc = RecedingHorizon(robot, OcpSettings(control="wrench", compiled=compiled), horizon_s)
    probe = MachineProbe()
    times, replays, probes, iterations, fallbacks, replay_mismatches = [], [], [], [], 0, 0
    slow: list[tuple[float, float, int, int]] = []  # ticks over 10 ms: wall, thread CPU [s], faults, preemptions
    parts = {"parameters_s": [], "solver_s": [], "trajectory_s": []}
    ticks = np.arange(0.0, sequence.duration + 1e-9, tick_s)
    steal_start, wall_start = steal_seconds(), time.perf_counter()
    for walk in range(walks):
        mpc.set_sequence(sequence)
        mpc.step(0.0)  # cold start: not a re-solve
        for t in tqdm(ticks[1:], desc=f"receding horizon ({'compiled' if compiled else 'interpreted'}, "
                                      f"walk {walk + 1}/{walks})"):
            twin = copy.copy(mpc)  # shares the OCP; step() rebinds, never mutates, the warm start
            usage_start = resource.getrusage(resource.RUSAGE_THREAD)
            result = mpc.step(float(t))
            usage_end = resource.getrusage(resource.RUSAGE_THREAD)
            if result.solve_time_s > 10e-3:
                slow.append((result.solve_time_s, usage_end.ru_utime + usage_end.ru_stime
                             - usage_start.ru_utime - usage_start.ru_stime,
                             usage_end.ru_majflt - usage_start.ru_majflt, usage_end.ru_nivcsw - usage_start.ru_nivcsw))
            replay = twin.step(float(t))
            probes.append(probe())
            times.append(result.solve_time_s)
            replays.append(min(result.solve_time_s, replay.solve_time_s))
            replay_mismatches += replay.iterations != result.iterations
            iterations.append(result.iterations)
            fallbacks += result.fallback
            if result.ok:
                for name, values in parts.items():
                    values.append(mpc._solution.timings[name])
    wall = time.perf_counter() - wall_start
    steal_end = steal_seconds()
    iteration_array = np.asarray(iterations)
    return {"horizon_s": horizon_s, "compiled": compiled, "intervals": mpc.ocp.intervals, "tick_s": tick_s,
            "walks": walks, "ticks": len(times), **time_percentiles(times),
            # the solver's own time per tick: the faster of two identical solves
            "solver_own": {**time_percentiles(replays), "iteration_mismatches": int(replay_mismatches)},
            # the same machine, same minutes: a fixed workload of about a tick's median
            "machine_probe": {"workload_s": probe.target_s, **time_percentiles(probes)},
            # where the ticks over 10 ms spent their time: the thread's own CPU time (a stall of
            # the virtual CPU is counted in it), major page faults and involuntary context switches
            "slow_ticks": {"count": len(slow),
                           "cpu_share_median": float(np.median([cpu / wall for wall, cpu, *_ in slow])) if slow else None,
                           "major_faults": int(sum(s[2] for s in slow)),
                           "involuntary_switches": int(sum(s[3] for s in slow))},
            "parts_median_s": {name: float(np.median(values)) for name, values in parts.items()},
            "parts_p99_s": {name: float(np.percentile(values, 99)) for name, values in parts.items()},
            # share of the machine's CPU time taken by the hypervisor during the run
            "steal_share": None if steal_start is None else (steal_end - steal_start) / (wall * (os.cpu_count() or 1)),
            "median_iterations": float(np.median(iteration_array)),
            "p99_iterations": float(np.percentile(iteration_array, 99)),
            "max_iterations": int(iteration_array.max()), "fallbacks": int(fallbacks)}


def collocation_baseline(robot, sequence: ContactSequence, intervals: int, ours) -> dict:
    """What a user writes first: Opti, trapezoidal collocation of the same
    dynamics, cost and quadratic CWC on the same grid, IPOPT defaults."""
    grid = ours.grid
    ocp = CentroidalOcp(robot, OcpSettings(control="wrench"), intervals)
    p, *_ = ocp.parameters(sequence, grid, initial_state(sequence, robot))
    P_int = p[9:9 + ocp.interval_parameter_size * intervals].reshape(ocp.interval_parameter_size, -1, order="F")
    P_node = p[9 + ocp.interval_parameter_size * intervals:].reshape(ocp.node_parameter_size, -1, order="F")
    reference = ours.wrench_reference
    opti = ca.Opti()
    X = opti.variable(9, intervals + 1)
    W = opti.variable(6, intervals + 1)
    x0 = initial_state(sequence, robot)
    opti.subject_to(X[:, 0] == x0)

    def rates(x, w):
        acceleration = G0 * w[:3] + GRAVITY
        return ca.vertcat(x[3:6], acceleration, G0 * (w[3:6] + ca.cross(reference - x[:3], w[:3]))), acceleration

    cost = 0
    settings = ocp.settings
    for k in range(intervals + 1):
        _, acceleration = rates(X[:, k], W[:, k])
        phase_params = P_int[:, min(k, intervals - 1)]
        for slot in range(2):
            base = 42 * slot
            direction, shape = P_node[base:base + 6, k], P_node[base + 6:base + 42, k].reshape(6, 6, order="F")
            axial = ca.dot(ca.DM(direction), W[:, k])
            opti.subject_to(axial >= 0)
            opti.subject_to(axial**2 - ca.sumsqr(ca.mtimes(ca.DM(shape), W[:, k])) >= 0)
        if P_node[-1, k] > 0:
            opti.subject_to(X[3:9, k] == 0)
        if k < intervals:
            h = grid.durations[k]
            f0, a0 = rates(X[:, k], W[:, k])
            f1, a1 = rates(X[:, k + 1], W[:, k + 1])
            opti.subject_to(X[:, k + 1] == X[:, k] + h / 2 * (f0 + f1))
            l0, l1 = ca.sumsqr(a0), ca.sumsqr(a1)
            r0, r1 = ca.sumsqr(f0[6:9]), ca.sumsqr(f1[6:9])
            cost += h / 2 * (settings.weight_com_acceleration * (l0 + l1)
                             + settings.weight_angular_momentum_rate * (r0 + r1)
                             + settings.weight_proxy * (ocp.proxy_cost(X[:3, k], ca.DM(phase_params))
                                                        + ocp.proxy_cost(X[:3, k + 1], ca.DM(phase_params))))
    opti.minimize(cost)
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes"})
    guess = ocp.initial_guess(sequence, grid, x0)  # the same "at rest on every node" start as ours
    opti.set_initial(X, guess[ocp.x_index].T)
    opti.set_initial(W, guess[ocp.wrench_index].T)
    start = time.perf_counter()
    solution = opti.solve()
    baseline_s = time.perf_counter() - start
    com = np.asarray(solution.value(X[:3, :])).T
    difference = float(np.sqrt(np.mean(np.sum((com - ours.trajectory.com) ** 2, axis=1))))
    return {"baseline_s": baseline_s, "baseline_iterations": int(solution.stats()["iter_count"]),
            "com_rms_difference_m": difference, "same_optimum": difference < 0.02}


def print_horizon(h: dict) -> None:
    steal = "n/a" if h["steal_share"] is None else f"{h['steal_share'] * 100:.1f} %"

    def line(d: dict) -> str:
        return (f"median {d['median_s'] * 1e3:.1f} ms, p90 {d['p90_s'] * 1e3:.1f} ms, p99 {d['p99_s'] * 1e3:.1f} ms, "
                f"max {d['max_s'] * 1e3:.1f} ms, {d['ticks_over_10ms']} over 10 ms")

    print(f"\nReceding horizon {h['horizon_s']} s ({'compiled' if h['compiled'] else 'interpreted'}), "
          f"{h['ticks']} ticks ({h['walks']} walks), {h['median_iterations']:.0f} iterations "
          f"(p99 {h['p99_iterations']:.0f}, max {h['max_iterations']}), {h['fallbacks']} fallbacks, steal {steal}")
    print(f"  real time:               {line(h)}")
    print(f"  solver's own (best of 2): {line(h['solver_own'])}"
          f" ({h['solver_own']['iteration_mismatches']} ticks with other iterations)")
    print(f"  machine probe ({h['machine_probe']['workload_s'] * 1e3:.0f} ms of fixed work): {line(h['machine_probe'])}")
    slow = h["slow_ticks"]
    if slow["count"]:
        print(f"  ticks over 10 ms: {slow['count']}, thread CPU time / wall median {slow['cpu_share_median']:.2f}, "
              f"{slow['major_faults']} major page faults, {slow['involuntary_switches']} involuntary context switches")
    print("  median parts: " + ", ".join(f"{name[:-2]} {value * 1e3:.2f} ms"
                                          for name, value in h["parts_median_s"].items()))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="fewer repeats and sizes")
    parser.add_argument("--horizon-only", action="store_true",
                        help="only the compiled receding horizon, printed (ocp.json is not written): a repeat run")
    args = parser.parse_args()
    robot = load_robot("talos")
    repeats = 1 if args.quick else 3
    results = {"machine": {"cpu_count": os.cpu_count(), "python": platform.python_version(),
                           "load_average": os.getloadavg(), "casadi": ca.__version__}}
    tick = 0.1 if args.quick else 0.01  # every 10 ms: the 100 Hz the target asks for
    # first, in a process that holds only the horizon's OCP, as the lpg node does: after
    # the Table I solves (338-interval OCPs in memory) the same ticks took 4.7 / 15.6 ms
    # median / p99 instead of 4.1 / 10.2 (same hour, idle machine; not the GC)
    results["horizon"] = horizon(robot, 2.0, tick)
    if args.horizon_only:
        print_horizon(results["horizon"])
        return
    results["horizon_interpreted"] = horizon(robot, 2.0, tick, compiled=False, walks=1)
    results["table1"] = table1(robot, repeats)
    sequence = load_scenario("flat_walk").sequence
    intervals = intervals_for(sequence)
    ocp = CentroidalOcp(robot, OcpSettings(control="wrench", compiled=True), intervals)
    ocp.solve(sequence)
    ours = ocp.solve(sequence)
    baseline = collocation_baseline(robot, sequence, intervals, ours)
    results["baseline"] = {"scenario": "flat_walk", "ours_s": ours.solve_time_s, **baseline,
                           "ratio": baseline["baseline_s"] / ours.solve_time_s}
    results["scaling"] = scaling(robot, [3, 9, 21] if args.quick else [3, 5, 11, 21, 31, 41])
    results["machine"]["load_average_end"] = os.getloadavg()  # other jobs share the cores: report both ends
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(results, indent=2))
    print(f"\nTable I (load average {results['machine']['load_average'][0]:.1f} at the start, "
          f"{results['machine']['load_average_end'][0]:.1f} at the end, on {results['machine']['cpu_count']} cores)")
    print(f"{'experiment':18} {'control':7} {'motion':>7} {'total':>8} {'solver':>8} {'iter':>5} {'per it':>8} "
          f"{'interp.':>8} {'paper':>7} {'x':>6}")
    for row in results["table1"]:
        print(f"{row['experiment']:18} {row['control']:7} {row['motion_s']:6.1f}s {row['total_s']:7.3f}s "
              f"{row['solver_s']:7.3f}s {row['iterations']:5d} {row['per_iteration_s'] * 1e3:6.1f}ms "
              f"{row['interpreted_total_s']:7.3f}s "
              f"{row.get('paper_total_s', float('nan')):6.2f}s {row.get('speedup_vs_paper', float('nan')):5.1f}")
    for key in ("horizon", "horizon_interpreted"):
        print_horizon(results[key])
    b = results["baseline"]
    print(f"Baseline Opti+IPOPT collocation: {b['baseline_s']:.3f} s vs ours {b['ours_s']:.3f} s "
          f"(x{b['ratio']:.1f}), CoM RMS difference {b['com_rms_difference_m'] * 1e3:.1f} mm")
    print("Scaling (phases: per-iteration ms): " + ", ".join(
        f"{r['phases']}: {r['per_iteration_s'] * 1e3:.1f}" for r in results["scaling"]))
    print(f"wrote {RESULTS}")


if __name__ == "__main__":
    main()
