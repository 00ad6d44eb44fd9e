"""Table II: the debris benchmark (paper Sec. VI-F).

Every scenario of each set is solved with three formulations (FWC: point
forces in Lorentz cones; CWC: the quadratic centroidal wrench cone; LWC:
the double-description linear cone); each converged, dynamically consistent
solution is then tracked by the whole-body IK. Records are appended to a
JSON-lines file as they finish, so an interrupted run keeps its results and
:func:`summarize` can aggregate any prefix of them. The centroidal solutions
are stored beside the records (one ``.npz`` each), so that a run with another
IK tracks them again instead of solving every OCP anew (:func:`run_debris`).
"""

from __future__ import annotations

import dataclasses
import gzip
import hashlib
import json
import time
import traceback
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Iterable, Sequence

import numpy as np

from ..trajectory import CentroidalTrajectory
from .debris import RANGES, DebrisTiming, debris_scenario
from .engine import EngineReport, run_tasks

if TYPE_CHECKING:
    from wb_ik import IkSettings, WholeBodyIk

    from ..contacts import ContactSequence
    from ..ocp import OcpSettings, OcpSolution

FORMULATIONS = ("FWC", "CWC", "LWC")
DEBRIS_EFFECTORS = ("left_sole", "right_sole")
"""The effectors a debris crossing puts in contact."""
LINEAR_CONE_ROWS = 320
"""Facet rows of the LWC OCP; a phase with more facets is counted as the
failure ``lwc_too_large`` (the paper counts double-description failures too)."""


@dataclass(frozen=True)
class DebrisConfig:
    """What one debris run solves.

    Attributes:
        friction: Friction coefficient of the stones (None: the robot's).
            The paper does not give it; with 0.3 no stone tilted more than
            atan(0.3) = 0.29 rad could hold the robot at rest (the ranges
            reach 0.49 rad combined), so most debris would be infeasible
            whatever the formulation.
        solver: NLP solver of the three OCPs. ``ipopt``, by measurement: on
            tilted stones fatrop and ipopt take identical iterates until the
            barrier parameter first drops below 1e-3 (~25 iterations); from
            there ipopt takes unregularised Newton steps and converges within
            a few iterations, while fatrop's inertia correction adds a primal
            regularisation of ~1e3 at every iteration, so its dual residual
            decays by ~1 % per iteration and half the CWC and most LWC solves hit the
            iteration cap at a feasible point (docs/experiments.md).
        tolerance: Solver tolerance (the OCP's default 1e-4).
        cwc_alpha: Inner scaling of the CWC formulation (``OcpSettings.cwc_alpha``):
            ``tuned`` per phase, as the paper suggests. At the paper's fixed 0.3
            (N = 100 per set) 23 of 100 difficult CWC crossings failed the IK
            (20 on CoM tracking): on tilted single supports the shrunken cone
            left the CoM no standing wrench.
        timing: Phase durations of every crossing.
        intervals_per_second: OCP shooting intervals per second of motion.
        ik_dt: Control period of the whole-body IK [s]: the pipeline's 100 Hz.
            At 5 ms the same CoM RMS (8 crossings: within 0.16 mm) for twice
            the time.
        with_ik: Run the IK on each successful centroidal solution.
        stones: Stepping stones per crossing (the paper's 12; fewer for tests).
        ik: ``IkSettings.fingerprint`` of ``config/ik.yaml``, which the
            workers track with: records of another IK are not resumed.
        weight_proxy: ``OcpSettings.weight_proxy`` of the three OCPs. 10, by
            measurement: at the OCP's default 1 the difficult plans the IK
            could not track squatted, their CoM 0.55 m (median) above the
            stance sole against 0.78 m in tracked plans (docs/experiments.md).
        weight_angular_momentum: ``OcpSettings.weight_angular_momentum``. 10:
            with the proxy at 10, the IK tracked 21 of those 23 plans against
            18 without the term (and 19 at 100).
        compiled: ``OcpSettings.compiled``: the NLP's functions as C (and,
            for the CWC, the alpha tuning's membership tests through the
            compiled dual Newton distribution, ``cwc.tune_alpha``).
        fallback_solver: Solver of a second, cold solve of the same OCP
            when ``solver`` fails (``CentroidalOcp.cold_solver``); the record
            then says ``fallback`` and keeps the first solve's status,
            iterations and time (``first_*``); its ``solve_s`` is both
            solves'. None: no second solve.
        solver_by_formulation: (formulation, solver) pairs overriding
            ``solver`` for some formulations: the fast path solves the CWC
            with fatrop and the FWC and LWC with ipopt (fatrop failed 2 of 6
            FWC crossings at its default barrier, and hit its cap on a
            difficult LWC at ~0.2 s an iteration, docs/experiments.md).
        fatrop_wrench_barrier_init: ``OcpSettings.barrier_init`` of a wrench
            formulation solved with fatrop (None: the OCP's default, 1e-3).
            1e-2: CWC on 8 crossings (difficult/simple 0-3), 7 converged in
            16-54 iterations, against 5 of 8 (19-137, the others at the
            201-iteration cap) at 3e-3.
        plan_effectors_only: Build each OCP for the effectors the crossings
            use (the feet; ``CentroidalOcp(effectors=...)``) instead of all
            of the robot's: the FWC has 24 force variables per node instead
            of 30 (the grippers' were free, regularised to 0 and inactive).
    """

    friction: float | None = 0.7
    solver: str = "ipopt"
    tolerance: float = 1e-4
    cwc_alpha: float | str = "tuned"
    timing: DebrisTiming = DebrisTiming()
    intervals_per_second: float = 10.0
    ik_dt: float = 0.01
    with_ik: bool = True
    stones: int = 12
    ik: str = field(default_factory=lambda: table2_ik_settings().fingerprint)
    weight_proxy: float = 10.0
    weight_angular_momentum: float = 10.0
    compiled: bool = False
    fallback_solver: str | None = None
    solver_by_formulation: tuple[tuple[str, str], ...] = ()
    fatrop_wrench_barrier_init: float | None = None
    plan_effectors_only: bool = False

    @classmethod
    def from_key(cls, key: dict[str, Any]) -> "DebrisConfig":
        """The config of a record's ``key``; records older than the weight
        fields were solved with the OCP's weights of then (1 and 0), older
        than ``compiled`` (and the fields after it) as the defaults of then."""
        values = {"weight_proxy": 1.0, "weight_angular_momentum": 0.0, "compiled": False, "fallback_solver": None,
                  "solver_by_formulation": (), "fatrop_wrench_barrier_init": None, "plan_effectors_only": False,
                  **key}
        values["solver_by_formulation"] = tuple(tuple(pair) for pair in values["solver_by_formulation"])
        return cls(**{**values, "timing": DebrisTiming(**values["timing"])})

    def solver_of(self, formulation: str) -> str:
        """The first solver of ``formulation``'s OCP (``solver_by_formulation``, else ``solver``)."""
        return dict(self.solver_by_formulation).get(formulation, self.solver)

    def ocp_settings(self, formulation: str) -> "OcpSettings":
        """The OcpSettings the runner solves ``formulation`` (FWC, CWC or LWC) with."""
        solver = self.solver_of(formulation)
        barrier = self.fatrop_wrench_barrier_init if solver == "fatrop" and formulation != "FWC" else None
        return formulation_settings(formulation, self.tolerance, solver, self.cwc_alpha,
                                    weight_proxy=self.weight_proxy, weight_angular_momentum=self.weight_angular_momentum,
                                    compiled=self.compiled, **({"barrier_init": barrier} if barrier is not None else {}))

    @property
    def solver_key(self) -> dict[str, Any]:
        """``key`` without the IK: what decides the OCPs' solutions."""
        return {**self.key, "ik": None}

    def solves_like(self, record: dict[str, Any]) -> bool:
        """``record`` was made with this config's OCPs, whatever its IK."""
        return {**record.get("config", {}), "ik": None} == self.solver_key

    @property
    def solver_digest(self) -> str:
        """Digest of ``solver_key``: the name of the folder of the solutions
        this config's OCPs give (another IK may reuse them)."""
        return hashlib.sha256(json.dumps(self.solver_key, sort_keys=True).encode()).hexdigest()[:12]

    @property
    def key(self) -> dict[str, Any]:
        """JSON form stored in every record: a run resumes only records of the same config."""
        return json.loads(json.dumps(asdict(self)))


def fast_config(config: DebrisConfig | None = None) -> DebrisConfig:
    """``config`` (default ``DebrisConfig()``) on the fast path (``table2 --fast``): compiled functions
    (the CWC's alpha tuned through the compiled dual Newton), the CWC on
    fatrop at barrier 1e-2 with ipopt on the same OCP when fatrop fails, the
    FWC and LWC on ipopt, OCPs of the feet only
    (tests/benchmarks/bench_debris_fast.py)."""
    return dataclasses.replace(config or DebrisConfig(), solver="ipopt", solver_by_formulation=(("CWC", "fatrop"),), compiled=True,
                               fallback_solver="ipopt", fatrop_wrench_barrier_init=1e-2, plan_effectors_only=True)


def table2_ik_settings() -> "IkSettings":
    """``config/ik.yaml`` as Table II's kinematic IK column measures it: CoM and effectors
    tracked as recorded (CoM weight 1000, kp 400, kd 40), no angular-momentum task and no
    torque rows. The debris plans keep the paper's L weight (10) and carry 40-110 kg m^2/s
    that no motion of TALOS produces: tracking L there cost the CoM (difficult seed 2:
    15 -> 40 mm RMS)."""
    from wb_ik import IkSettings

    shipped = IkSettings.from_yaml()
    return dataclasses.replace(
        shipped, com=dataclasses.replace(shipped.com, weight=1000.0, kp=400.0, kd=40.0),
        angular_momentum=dataclasses.replace(shipped.angular_momentum, weight=0.0),
        limits=dataclasses.replace(shipped.limits, effort_fraction=0.0))


def formulation_settings(name: str, tolerance: float = 1e-4, solver: str = "ipopt", cwc_alpha: float | str = "tuned",
                         **weights: float):
    """OcpSettings of a formulation (FWC, CWC or LWC); ``weights`` are OcpSettings' ``weight_*``
    (or any other of its fields)."""
    from ..ocp import OcpSettings

    # Table II as measured (the paper's problem, and the stored records'): full friction
    # cones, no angular-momentum bound, the rest where the motion stops
    weights = {"friction_margin": 0.0, "max_body_rate": None, "rest_centred": False, **weights}
    if name == "FWC":
        return OcpSettings(control="forces", tolerance=tolerance, solver=solver, **weights)
    if name == "CWC":
        return OcpSettings(control="wrench", tolerance=tolerance, solver=solver, cwc_alpha=cwc_alpha, **weights)
    return OcpSettings(control="wrench", wrench_cone="linear", linear_cone_rows=LINEAR_CONE_ROWS,
                       tolerance=tolerance, solver=solver, **weights)


def intervals_for(duration: float, phases: int, per_second: float) -> int:
    """Shooting intervals for a sequence of ``duration`` [s] + 0.2 s at rest (>= 2 per phase)."""
    return max(int(round(per_second * (duration + 0.2))), 2 * phases + 2)


def ik_failure_kinds(message: str) -> list[str]:
    """Failure kinds named in a FeasibilityReport message."""
    keys = (("QP", "ik_qp_failed"), ("CoM RMS", "ik_com_tracking"), ("drift", "ik_contact_drift"),
            ("touch-down", "ik_touchdown"), ("limit violations", "ik_joint_limits"), ("torque", "ik_torque"))
    kinds = [kind for key, kind in keys if key in message]
    return kinds or ["ik_other"]


class DebrisWorker:
    """Builds the OCPs and the IK once, then runs scenarios (one process each)."""

    def __init__(self, config: DebrisConfig, solutions: Path | None = None) -> None:
        from ..robot import load_robot

        self.config = config
        self.solutions = solutions
        self.robot = load_robot("talos")
        self._ocps: dict[tuple[str, int], Any] = {}
        self._ik_settings: "IkSettings | None" = None

    def ocp(self, formulation: str, intervals: int):
        """The OCP of a formulation and size, built on first use."""
        from ..ocp import CentroidalOcp

        key = (formulation, intervals)
        if key not in self._ocps:
            effectors = DEBRIS_EFFECTORS if self.config.plan_effectors_only else None
            ocp = CentroidalOcp(self.robot, self.config.ocp_settings(formulation), intervals, effectors)
            if self.config.fallback_solver not in (None, ocp.settings.solver):
                ocp.cold_solver(self.config.fallback_solver)  # now: a first fallback would time its compilation
            self._ocps[key] = ocp
        return self._ocps[key]

    def ik(self) -> "WholeBodyIk":
        """A new whole-body IK (about 1 ms): one per track, because a
        WholeBodyIk warm-starts its QPs from its previous track's last
        solution, which made a record depend on what its process had tracked
        before (CoM RMS 1e-10 apart, and one verdict flipped by a QP failure,
        between a 2-worker cluster and a serial run of the same 4 crossings)."""
        from wb_ik import WholeBodyIk

        if self._ik_settings is None:
            self._ik_settings = table2_ik_settings()
        return WholeBodyIk(self.robot, self._ik_settings)

    def sequence(self, set_name: str, seed: int) -> "ContactSequence":
        """The crossing of a set and seed (raises PlanError)."""
        return debris_scenario(set_name, seed, self.config.timing, self.config.friction, self.config.stones).sequence

    def track(self, sequence: "ContactSequence", trajectory: CentroidalTrajectory,
              ik: "WholeBodyIk | None" = None) -> dict[str, Any]:
        """The IK fields of a record (all named ``ik_*``): ``trajectory``
        tracked by ``ik`` (default this worker's)."""
        # the consistency check accepted zero forces where the exact distribution is NaN: so does the IK
        forces = {name: np.nan_to_num(f, nan=0.0) for name, f in trajectory.contact_forces.items()}
        trajectory = dataclasses.replace(trajectory, contact_forces=forces)
        start = time.perf_counter()
        report = (ik or self.ik()).track(sequence, trajectory, dt=self.config.ik_dt).report
        result: dict[str, Any] = {"ik_s": time.perf_counter() - start, "ik_message": report.message,
                                  "ik_com_rms_m": report.com_rms_m, "ik_contact_drift_m": report.contact_drift_m,
                                  "ik_touchdown_error_m": report.touchdown_error_m,
                                  "ik_limit_violations": report.limit_violations}
        kinds = [] if report.success else ik_failure_kinds(report.message)
        # Issue 7's criterion: tracking within the IK's tolerances, no QP failure and
        # no joint-limit violation; torques over the effort limits are counted apart.
        result["ik_torque_over_limit"] = "ik_torque" in kinds
        result["ik_torque_ratio_max"] = report.torque_ratio_max
        result["ik_reasons"] = [kind for kind in kinds if kind != "ik_torque"]
        result["ik_success"] = not result["ik_reasons"] and report.limit_violations == 0
        if report.limit_violations and "ik_joint_limits" not in result["ik_reasons"]:
            result["ik_reasons"].append("ik_joint_limits")
        return result

    def solve(self, formulation: str, sequence: "ContactSequence") -> tuple["OcpSolution", dict[str, Any]]:
        """The OCP of ``formulation`` on ``sequence``, checked for OCP success:
        the solution and the OCP fields of a record (raises what the OCP raises)."""
        from .consistency import check_consistency

        intervals = intervals_for(sequence.duration, len(sequence.phases), self.config.intervals_per_second)
        ocp = self.ocp(formulation, intervals)
        solution = ocp.solve(sequence)
        setup_s, plugin = solution.timings["parameters_s"], ocp.settings.solver
        first = None
        fallback = self.config.fallback_solver
        if fallback not in (None, plugin) and not ocp.cold_solver(plugin).stats().get("success", False):
            first, plugin = solution, fallback
            solution = ocp.solve(sequence, plugin=fallback)
        result: dict[str, Any] = {"ocp_success": False, "converged": solution.converged, "status": solution.status,
                                  "iterations": solution.iterations, "setup_s": setup_s,
                                  "solve_s": solution.solve_time_s + (first.solve_time_s if first else 0.0)}
        if first is not None:
            result.update(fallback=True, first_status=first.status, first_iterations=first.iterations,
                          first_s=first.solve_time_s)
        # ``converged`` also needs finite forces; a solver success whose wrench has no exact
        # force distribution at some node is the check's ``no_force_distribution``, below.
        if not ocp.cold_solver(plugin).stats().get("success", False):
            result["reason"] = f"ocp_{solution.status}"
            return solution, result
        start = time.perf_counter()
        check = check_consistency(ocp, sequence, solution.grid, solution.trajectory)
        result["check_s"] = time.perf_counter() - start
        result.update(missing_nodes=check.missing_nodes, cone_violation=check.cone_violation,
                      force_residual=check.force_residual, torque_residual=check.torque_residual)
        result["ocp_success"] = check.consistent
        if not check.consistent:
            result["reason"] = "no_force_distribution" if check.missing_nodes else "inconsistent_forces"
        return solution, result

    def run(self, set_name: str, seed: int) -> dict[str, Any]:
        """One scenario through every formulation, its OCP successes stored
        in ``solutions`` (if set); never raises."""
        record, trajectories = self.crossing(set_name, seed)
        if self.solutions is not None:
            for name, trajectory in trajectories.items():
                save_trajectory(self.solutions / name, trajectory)
        return record

    def crossing(self, set_name: str, seed: int) -> tuple[dict[str, Any], dict[str, CentroidalTrajectory]]:
        """One scenario through every formulation: its record and its OCP
        successes' trajectories by ``solution_name``; never raises."""
        from ..exceptions import PlanError

        record: dict[str, Any] = {"set": set_name, "seed": seed, "config": self.config.key, "results": {}}
        trajectories: dict[str, CentroidalTrajectory] = {}
        try:
            sequence = self.sequence(set_name, seed)
        except PlanError as error:
            record["results"] = {f: {"reason": f"plan_{error.reason}"} for f in FORMULATIONS}
            return record, trajectories
        for formulation in FORMULATIONS:
            result: dict[str, Any] = {"ocp_success": False, "ik_success": False}
            try:
                solution, fields = self.solve(formulation, sequence)
                result.update(fields)
                if result["ocp_success"]:
                    trajectories[solution_name(set_name, seed, formulation)] = solution.trajectory
                if result["ocp_success"] and self.config.with_ik:
                    result.update(self.track(sequence, solution.trajectory))
            except PlanError as error:
                result["reason"] = error.reason
            except Exception as error:  # a scenario must never stop the benchmark
                result["reason"] = f"exception_{type(error).__name__}"
                result["traceback"] = traceback.format_exc(limit=3)
            record["results"][formulation] = result
        return record, trajectories

    def retrack(self, record: dict[str, Any], trajectories: dict[str, CentroidalTrajectory] | None = None
                ) -> dict[str, Any]:
        """``record`` (of this config but another IK) with its IK fields made
        again from its stored solutions (``trajectories`` by ``solution_name``,
        default read from ``solutions``); never raises."""
        new = {**record, "config": self.config.key, "results": {}}
        sequence = None
        for formulation, old in record["results"].items():
            result = {key: value for key, value in old.items() if not key.startswith("ik_")}
            if old.get("ocp_success"):  # then the crossing is a valid plan (no PlanError)
                try:
                    if sequence is None:
                        sequence = self.sequence(record["set"], record["seed"])
                    name = solution_name(record["set"], record["seed"], formulation)
                    trajectory = trajectories[name] if trajectories is not None else \
                        load_trajectory(self.solutions / name)
                    result.update(self.track(sequence, trajectory))
                except Exception as error:  # a scenario must never stop the benchmark
                    result.update(ik_success=False, reason=f"exception_{type(error).__name__}",
                                  traceback=traceback.format_exc(limit=3))
            else:
                result["ik_success"] = False
            new["results"][formulation] = result
        return new


TRAJECTORY_ARRAYS = ("times", "com", "com_velocity", "com_acceleration", "angular_momentum", "angular_momentum_rate")


def solution_name(set_name: str, seed: int, formulation: str) -> str:
    """File name of a stored centroidal solution."""
    return f"{set_name}_{seed:04d}_{formulation}.npz"


def save_trajectory(path: Path, trajectory: CentroidalTrajectory) -> None:
    """Store a centroidal trajectory (compressed npz, written atomically)."""
    arrays = {name: getattr(trajectory, name) for name in TRAJECTORY_ARRAYS}
    arrays.update({f"force:{name}": forces for name, forces in trajectory.contact_forces.items()})
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(path.name + ".partial")
    with partial.open("wb") as sink:
        np.savez_compressed(sink, mass=trajectory.mass, plan_id=trajectory.plan_id, **arrays)
    partial.replace(path)


def load_trajectory(path: Path) -> CentroidalTrajectory:
    """A trajectory stored by :func:`save_trajectory`."""
    with np.load(path) as data:
        forces = {key.split(":", 1)[1]: data[key] for key in data.files if key.startswith("force:")}
        return CentroidalTrajectory(**{name: data[name] for name in TRAJECTORY_ARRAYS}, contact_forces=forces,
                                    mass=float(data["mass"]), plan_id=int(data["plan_id"]))


_WORKERS: dict[str, DebrisWorker] = {}
"""This process's workers, by config (a Dask worker builds its OCPs once per config)."""


def debris_task(item: tuple[str, int] | tuple[dict[str, Any], dict[str, CentroidalTrajectory]],
                config: DebrisConfig) -> tuple[dict[str, Any], dict[str, CentroidalTrajectory]]:
    """One engine task: a (set, seed) crossing solved, or a (record, its stored
    trajectories) of another IK tracked again. Returns the record and the
    trajectories to store (none for a retrack): the process that runs the job
    writes both, so a worker on another machine needs no shared disk."""
    name = json.dumps(config.key, sort_keys=True)
    if name not in _WORKERS:
        _WORKERS[name] = DebrisWorker(config)
    worker = _WORKERS[name]
    if isinstance(item[0], dict):
        return worker.retrack(*item), {}
    return worker.crossing(*item)


def retrackable(record: dict[str, Any], config: DebrisConfig, solutions: Path) -> bool:
    """``record`` differs from ``config`` only by its IK, and every OCP success of it is stored."""
    return (config.solves_like(record) and config.with_ik
            and all((solutions / solution_name(record["set"], record["seed"], formulation)).is_file()
                    for formulation, result in record["results"].items() if result.get("ocp_success")))


def work_items(count: int, sets: Iterable[str] = tuple(RANGES), first_seed: int = 0) -> list[tuple[str, int]]:
    """(set, seed) pairs, the sets interleaved so any prefix is balanced."""
    return [(s, seed) for seed in range(first_seed, first_seed + count) for s in sets]


def run_debris(count: int, records_path: Path, config: DebrisConfig = DebrisConfig(), workers: int = 2,
               sets: Iterable[str] = tuple(RANGES), resume: bool = True, progress: bool = True,
               solutions: Path | None = None, address: str | None = None,
               on_report: Callable[[EngineReport], None] | None = None) -> list[dict]:
    """Run ``count`` scenarios per set and append their records to ``records_path``.

    The crossings are tasks of the Dask engine (``engine.run_tasks``): a
    LocalCluster of ``workers`` processes, or the cluster at ``address``.
    Each crossing is seeded by its (set, seed), so its record does not depend
    on the worker nor on the order. Records and solutions are written here,
    as the tasks finish.

    Args:
        count: Scenarios per set (seeds 0 .. count - 1).
        records_path: JSON-lines file, one record per scenario.
        config: What to solve.
        workers: Local worker processes (each builds its OCPs once); 0 runs
            the crossings in this process, one after the other.
        sets: Debris sets to run.
        resume: Skip (set, seed) pairs already in ``records_path``; a
            record that differs from ``config`` only by its IK and whose
            solutions are stored is tracked again instead of solved again.
        progress: Show a tqdm bar.
        solutions: Folder of the stored centroidal solutions; default
            ``debris_solutions`` beside ``records_path``. They go into its
            subfolder ``config.solver_digest``, so that the records of
            another OCP config never meet them.
        address: A Dask scheduler (``tcp://host:port``) instead of a local cluster.
        on_report: Called with the engine's report (retried and failed
            crossings: a failed one has no record, so a resumed run does it).

    Returns:
        Every record of the requested items (old and new).
    """
    current = table2_ik_settings().fingerprint
    if config.with_ik and config.ik != current:
        raise ValueError(f"the run asks for the IK {config.ik}, but config/ik.yaml and this code are {current}")
    records_path = Path(records_path)
    records_path.parent.mkdir(parents=True, exist_ok=True)
    solutions = (Path(solutions) if solutions is not None else records_path.parent / "debris_solutions") \
        / config.solver_digest
    items = work_items(count, sets)
    records = read_records(records_path) if resume else []
    done = {(r["set"], r["seed"]): r for r in matching(records, config)}
    if not resume:
        records_path.write_text("")
    stored = {(r["set"], r["seed"]): r for r in records if retrackable(r, config, solutions)}
    todo = [item for item in items if item not in done]
    tasks = [(stored[item], _stored_trajectories(stored[item], solutions)) if item in stored else item
             for item in todo]

    def keep(task: Any, result: tuple[dict[str, Any], dict[str, CentroidalTrajectory]]) -> None:
        record, trajectories = result
        for name, trajectory in trajectories.items():
            save_trajectory(solutions / name, trajectory)
        # reopened per record: a long run must survive git replacing the committed file
        # (checkout, stash), which would leave an open handle writing to a deleted inode
        with records_path.open("a") as sink:
            sink.write(json.dumps(record) + "\n")
        done[(record["set"], record["seed"])] = record

    report = run_tasks(debris_task, tasks, [f"debris-{s}-{seed}" for s, seed in todo], keep, address=address,
                       workers=workers, progress=progress, description="debris", config=config)
    if on_report is not None:
        on_report(report)
    return [done[item] for item in items if item in done]


def _stored_trajectories(record: dict[str, Any], solutions: Path) -> dict[str, CentroidalTrajectory]:
    """The stored solutions of a record's OCP successes, by ``solution_name``."""
    names = [solution_name(record["set"], record["seed"], formulation)
             for formulation, result in record["results"].items() if result.get("ocp_success")]
    return {name: load_trajectory(solutions / name) for name in names}


def compressed_records(path: Path) -> Path:
    """The commit-ready form of a records file: ``<name>.gz`` beside it."""
    path = Path(path)
    return path if path.suffix == ".gz" else path.with_name(path.name + ".gz")


def read_records(path: Path) -> list[dict]:
    """Records of a JSON-lines file, plain or gzip (a truncated last line is ignored).

    ``path`` names the working file (``debris_records.jsonl``, not committed); when it
    does not exist, the committed ``debris_records.jsonl.gz`` beside it is read.
    """
    path = Path(path)
    if not path.is_file():
        path = compressed_records(path)
        if not path.is_file():
            return []
    text = gzip.decompress(path.read_bytes()).decode() if path.suffix == ".gz" else path.read_text()
    records = []
    for line in text.splitlines():
        try:
            records.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return records


def restore_records(path: Path) -> int:
    """Start the working records file from the committed ``.gz`` when it is missing
    (a fresh clone), so that a resumed run appends to every earlier record.

    Returns:
        The number of records restored (0: the working file exists, or no ``.gz``).
    """
    path, packed = Path(path), compressed_records(path)
    if path.is_file() or not packed.is_file():
        return 0
    text = gzip.decompress(packed.read_bytes()).decode()
    path.write_text(text)
    return len(text.splitlines())


def publish_records(path: Path) -> Path:
    """Write the commit-ready ``<name>.gz`` of a complete run's working records file.

    The bytes depend on the records alone (no timestamp or file name in the gzip
    header): publishing the same records twice changes nothing in git.
    """
    path, packed = Path(path), compressed_records(path)
    partial = packed.with_name(packed.name + ".partial")
    with partial.open("wb") as raw, gzip.GzipFile(filename="", mode="wb", fileobj=raw, mtime=0) as sink:
        sink.write(path.read_bytes())
    partial.replace(packed)  # never a half-written .gz
    return packed


def matching(records: list[dict], config: DebrisConfig) -> list[dict]:
    """The records made with ``config`` (a records file may hold older runs' records too)."""
    return [r for r in records if r.get("config") == config.key]


def summarize(records: list[dict], requested: int | None = None) -> dict[str, Any]:
    """debris.json: per set and formulation, n, success rates, failure counts, solve times.

    Args:
        records: Scenario records (one per set and seed).
        requested: Scenarios per set that were asked for (reported beside n).
    """
    summary: dict[str, Any] = {}
    for set_name in RANGES:
        rows = [r for r in records if r["set"] == set_name]
        per_set: dict[str, Any] = {"range_low": RANGES[set_name][0].tolist(),
                                   "range_high": RANGES[set_name][1].tolist()}
        for formulation in FORMULATIONS:
            results = [r["results"][formulation] for r in rows if formulation in r["results"]]
            n = len(results)
            failures: dict[str, int] = {}
            for result in results:
                if "reason" in result:
                    failures[result["reason"]] = failures.get(result["reason"], 0) + 1
                for kind in result.get("ik_reasons", []):
                    failures[kind] = failures.get(kind, 0) + 1
            solve = np.array([r["solve_s"] for r in results if "solve_s" in r])
            ik_time = [r["ik_s"] for r in results if "ik_s" in r]
            ocp_ok = sum(bool(r.get("ocp_success")) for r in results)
            torque_over = sum(bool(r.get("ik_torque_over_limit")) for r in results)
            ik_ok = sum(bool(r.get("ik_success")) for r in results)
            per_set[formulation] = {
                "n": n, "requested": requested,
                "ocp_success": ocp_ok / n if n else None,
                "ik_success": ik_ok / n if n else None,
                "ik_success_given_ocp": ik_ok / ocp_ok if ocp_ok else None,
                "failures": dict(sorted(failures.items())),
                "ik_torque_over_limit": torque_over,
                "solve_s": {"median": float(np.median(solve)) if len(solve) else None,
                            "p90": float(np.percentile(solve, 90)) if len(solve) else None},
                "ik_s_median": float(np.median(ik_time)) if ik_time else None,
                "iterations_median": float(np.median([r["iterations"] for r in results if "iterations" in r]))
                if any("iterations" in r for r in results) else None,
            }
        summary[set_name] = per_set
    return summary


def compare_ik(records: list[dict], config: DebrisConfig, iks: Sequence[str] = ()) -> dict[str, Any]:
    """The IKs of the records that share ``config``'s OCPs, on the plans they all tracked.

    Records of the same crossing and solver config but another IK track the
    same stored solutions, so their IK fields compare the IKs alone.

    Args:
        records: Records of any configs.
        config: Whose OCPs (``solver_key``) the plans must come from.
        iks: Prefixes of the IK fingerprints to compare (e.g. ``r3``); all by default.

    Returns:
        ``plans`` (OCP successes every IK tracked), per IK fingerprint
        (``by_ik``): ``tracked``, CoM RMS ``com_rms_median_m`` and
        ``com_rms_max_m`` [m]; and ``differ``: the plans whose IK success
        differs, as (set, seed, formulation, {ik: (success, CoM RMS [m])}).
    """
    latest: dict[tuple[str, int, str], dict[str, dict]] = {}
    for record in records:
        ik = record.get("config", {}).get("ik")
        if not config.solves_like(record) or (iks and not any(ik.startswith(prefix) for prefix in iks)):
            continue
        for formulation, result in record["results"].items():
            if result.get("ocp_success") and "ik_success" in result:
                latest.setdefault((record["set"], record["seed"], formulation), {})[ik] = result
    compared = sorted({ik for results in latest.values() for ik in results})
    common = {plan: results for plan, results in latest.items() if len(results) == len(compared)}
    by_ik = {}
    for ik in compared:
        rms = np.array([results[ik]["ik_com_rms_m"] for results in common.values()])
        by_ik[ik] = {"tracked": sum(bool(results[ik]["ik_success"]) for results in common.values()),
                     "com_rms_median_m": float(np.median(rms)) if len(rms) else None,
                     "com_rms_max_m": float(rms.max()) if len(rms) else None}
    differ = [(*plan, {ik: (bool(results[ik]["ik_success"]), results[ik]["ik_com_rms_m"]) for ik in compared})
              for plan, results in sorted(common.items())
              if len({bool(result["ik_success"]) for result in results.values()}) > 1]
    return {"plans": len(common), "by_ik": by_ik, "differ": differ}
