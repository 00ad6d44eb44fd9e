"""SL1M-style contact planner: which surface each step uses and where on it.

One mixed-integer linear program (``scipy.optimize.milp``, HiGHS) over a
fixed number of steps ``N``; the effectors move in the gait's cyclic order
(TALOS: right, left, ...). Per step j (effector f(j) makes a contact):

* a foothold p_j [m], a CoM c_j [m] for the support after it, a binary
  m_j (the step moves; steps that do not move come last and are dropped),
  and per surface s a binary b_js (p_j is on s);
* foothold on the chosen surface, with the sole inside the polygon: the
  disjunctive (convex-hull) form p_j = sum_s y_js, G_s y_js <= h'_s b_js,
  n_s . y_js = d_s b_js, with h'_s the edges pulled in by the sole's
  corners in the foot's orientation plus a margin;
* reach: for every effector e in contact after step j, placed at p_e with
  rotation R_e on surface s, c_j - p_e = sum_s R_s x_s with A_e x_s <= b_e b_es:
  the CoM lies in e's proxy polytope (:mod:`.reach`) in e's contact frame,
  exactly as the OCP's proxy term reads it;
* step length <= the robot's ``max_step_length`` (an octagon), no
  crossing (left effectors stay left of right ones by ``min_lateral``)
  and, for soles, no overlap (apart sideways or lengthwise, one binary each);
* the goal: the mean of the final footholds within ``goal_tolerance`` of the goal (x, y).

The cost counts the steps and pulls each support's CoM towards the centre
of its polygon at the proxy's mean height (L1). Orientation is fixed per
step (yaw from the start's towards the goal's, at most ``max_turn`` per
step; roll and pitch from the surface's normal), so everything is linear.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np
from scipy import sparse
from scipy.optimize import Bounds, LinearConstraint, milp

from centroidal_lpg.contacts import (ContactPatch, ContactSequence, Step, expand_steps,
                                     rotation_from_rpy)
from centroidal_lpg.exceptions import LpgError
from centroidal_lpg.robot import RobotConfig

from .reach import RobotReach
from .terrain import Surface, Terrain

GAITS = {"talos": ("right_sole", "left_sole"), "solo12": ("HL_FOOT", "FL_FOOT", "HR_FOOT", "FR_FOOT")}
"""Default cyclic stepping order per robot (the hand-written scenarios')."""
LEFT_OF = {"talos": (("left_sole", "right_sole"),),
           "solo12": (("FL_FOOT", "FR_FOOT"), ("HL_FOOT", "HR_FOOT"))}
"""(left, right) effector pairs that must not cross."""
AHEAD_OF = {"solo12": (("FL_FOOT", "HL_FOOT"), ("FR_FOOT", "HR_FOOT"))}
"""(front, hind) effector pairs that must not cross lengthwise."""


class PlanningError(LpgError):
    """No contact plan.

    Attributes:
        reason: ``infeasible`` (no plan within ``steps`` steps: a gap too
            wide, a step too high, a goal off the terrain), ``start_off_terrain``,
            ``no_surface`` (an effector may use no surface), ``solver`` (HiGHS
            stopped without a verdict, e.g. time limit).
        detail: Explanation for people.
        steps: Steps of the problem that was solved (0 when none was).
        effector: The effector concerned, '' for plan-wide problems.
    """

    def __init__(self, reason: str, detail: str, steps: int = 0, effector: str = "") -> None:
        super().__init__(f"[{reason}] {detail}")
        self.reason = reason
        self.detail = detail
        self.steps = steps
        self.effector = effector


@dataclass(frozen=True)
class Timing:
    """Phase durations of a planned plan [s]; defaults: ContactPlan's compact form.

    Attributes:
        initial: Support before the first step.
        swing: Each swing.
        support: Support after each touch-down.
        final: Support at the end.
    """

    initial: float = 1.0
    swing: float = 0.8
    support: float = 0.2
    final: float = 1.0


@dataclass(frozen=True)
class PlannerSettings:
    """What the planner may do.

    Attributes:
        max_steps: Steps N of the MILP (unused ones are dropped).
        gait: Cyclic stepping order; empty: ``GAITS[robot]``.
        max_step_length: Longest step [m]; 0: the robot's ``reach.max_step_length``.
        goal_tolerance: Largest |x|, |y| offset of the final stance's centre from the goal [m].
        sole_margin: Clearance of the sole's edges inside a polygon [m].
        min_lateral: Least sideways distance of a left effector from its right one [m].
        sole_gap: Least clearance between two soles in contact [m].
        max_turn: Largest yaw change per step [rad].
        back_step: Farthest an effector may step back, along the way to the
            goal and in the order of the surfaces along it [m].
        max_tilt: Steepest surface an effector may use [rad]; 0: the proxy's
            learning rule (its ``max_angle_deg``).
        weight_step: Cost of one step [-].
        weight_length: Cost of a step's L1 length [1/m].
        weight_excess: Cost of a step's L1 length beyond ``comfortable_step`` [1/m].
        comfortable_step: Step length without extra cost [m]; 0: half the
            robot's ``reach.max_step_length``.
        weight_com: Cost of a support's CoM L1 distance to its centre [1/m].
        max_attempts: Stage-1 surface choices tried before the plan is infeasible.
        mip_gap: Relative optimality gap at which HiGHS stops [-].
        time_limit: HiGHS time limit per program [s].
        timing: Phase durations of the output.
    """

    max_steps: int = 16
    gait: tuple[str, ...] = ()
    max_step_length: float = 0.0
    goal_tolerance: float = 0.05
    sole_margin: float = 0.01
    min_lateral: float = 0.05
    sole_gap: float = 0.01
    max_turn: float = 0.3
    back_step: float = 0.05
    max_tilt: float = 0.0
    weight_step: float = 0.02
    weight_length: float = 0.1
    weight_excess: float = 1.0
    comfortable_step: float = 0.0
    weight_com: float = 1.0
    max_attempts: int = 5
    mip_gap: float = 0.05
    time_limit: float = 10.0
    timing: Timing = field(default_factory=Timing)


@dataclass(frozen=True)
class PlannedStep:
    """A contact the plan makes.

    Attributes:
        effector: Effector name.
        patch: Its placement (friction 0 = the robot's default).
        surface: Index of the surface in the terrain.
        com_world: CoM of the support after the touch-down the planner found [m], shape (3,).
    """

    effector: str
    patch: ContactPatch
    surface: int
    com_world: np.ndarray


@dataclass(frozen=True)
class ContactPlanResult:
    """A plan: the start, the steps and their timings.

    Attributes:
        robot: Robot name.
        start: Contacts at the start.
        steps: Steps in order.
        timing: Phase durations [s].
        solve_s: Wall time of the whole plan() call [s].
        milp_s: Wall time of HiGHS [s].
        objective: Cost of the plan [-].
        attempts: Stage-1 surface choices tried.
    """

    robot: str
    start: tuple[ContactPatch, ...]
    steps: tuple[PlannedStep, ...]
    timing: Timing
    solve_s: float
    milp_s: float
    objective: float
    attempts: int = 1

    def to_sequence(self, plan_id: int = 0) -> ContactSequence:
        """The timed contact sequence (the compact form expanded like ``contact_sequence`` does)."""
        t = self.timing
        steps = [Step(s.effector, s.patch, t.swing, t.support) for s in self.steps]
        return expand_steps(self.robot, self.start, steps, t.initial, t.final, plan_id)

    def to_scenario_dict(self, name: str = "planned") -> dict[str, Any]:
        """The plan in the scenario YAML's compact form (``centroidal_lpg.scenario``)."""
        def placement(patch: ContactPatch) -> dict[str, Any]:
            out: dict[str, Any] = {"xyz": np.round(patch.position_world, 6).tolist(),
                                   "rpy": np.round(rpy_of(patch.rotation_world), 6).tolist()}
            if patch.friction_coefficient > 0:
                out["mu"] = float(patch.friction_coefficient)
            return out
        t = self.timing
        return {"name": name, "robot": self.robot, "initial_duration": t.initial, "final_duration": t.final,
                "swing_duration": t.swing, "support_duration": t.support,
                "start": {p.effector: placement(p) for p in self.start},
                "steps": [{"effector": s.effector, **placement(s.patch)} for s in self.steps]}


def rpy_of(rotation: np.ndarray) -> np.ndarray:
    """(roll, pitch, yaw) [rad] of R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r = np.asarray(rotation, float)
    return np.array([math.atan2(r[2, 1], r[2, 2]), -math.asin(max(-1.0, min(1.0, r[2, 0]))),
                     math.atan2(r[1, 0], r[0, 0])])


def surface_rotation(normal_world: np.ndarray, yaw: float) -> np.ndarray:
    """Contact rotation with z along ``normal_world`` and heading ``yaw`` [rad]:
    Rz(yaw) Ry(pitch) Rx(roll) (the debris generator's for yaw 0)."""
    c, s = math.cos(yaw), math.sin(yaw)
    n = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]]) @ np.asarray(normal_world, float)
    roll = math.asin(max(-1.0, min(1.0, -n[1])))
    pitch = math.atan2(n[0], n[2])
    return rotation_from_rpy(roll, pitch, yaw)


def yaw_of(rotation: np.ndarray) -> float:
    """Heading [rad] of a contact rotation (its x axis in the horizontal plane)."""
    x = np.asarray(rotation, float)[:, 0]
    return math.atan2(x[1], x[0])


class _Program:
    """Sparse MILP under construction: named variable blocks and rows."""

    def __init__(self) -> None:
        self.size = 0
        self.lower: list[float] = []
        self.upper: list[float] = []
        self.integer: list[int] = []
        self.cost: list[float] = []
        self.rows: list[int] = []
        self.cols: list[int] = []
        self.vals: list[float] = []
        self.row_low: list[float] = []
        self.row_high: list[float] = []

    def add(self, count: int, low: float = -np.inf, high: float = np.inf, binary: bool = False) -> np.ndarray:
        index = np.arange(self.size, self.size + count)
        self.size += count
        self.lower += [0.0 if binary else low] * count
        self.upper += [1.0 if binary else high] * count
        self.integer += [1 if binary else 0] * count
        self.cost += [0.0] * count
        return index

    def row(self, terms: Sequence[tuple[int, float]], low: float, high: float) -> None:
        row = len(self.row_low)
        for col, val in terms:
            if val != 0.0:
                self.rows.append(row)
                self.cols.append(int(col))
                self.vals.append(float(val))
        self.row_low.append(low)
        self.row_high.append(high)

    def cost_of(self, x: np.ndarray) -> float:
        return float(np.dot(self.cost, x))

    def solve(self, time_limit: float, gap: float):
        matrix = sparse.csr_array((self.vals, (self.rows, self.cols)), shape=(len(self.row_low), self.size))
        return milp(np.array(self.cost), integrality=np.array(self.integer),
                    bounds=Bounds(np.array(self.lower), np.array(self.upper)),
                    constraints=LinearConstraint(matrix, np.array(self.row_low), np.array(self.row_high)),
                    options={"time_limit": time_limit, "presolve": True, "mip_rel_gap": gap})


class SurfacePlanner:
    """Plans footholds on a terrain towards a goal (see the module docstring).

    Args:
        robot: The robot's config (effectors, soles, reach limits).
        reach: The proxy polytopes of its effectors.
        settings: Planner settings.
    """

    def __init__(self, robot: RobotConfig, reach: RobotReach, settings: PlannerSettings = PlannerSettings()) -> None:
        self.robot = robot
        self.reach = reach
        self.settings = settings
        self.gait = settings.gait or GAITS[robot.name]
        for name in self.gait:
            if name not in reach.polytopes:
                raise ValueError(f"no reach polytope for '{name}' (the proxy has {sorted(reach.polytopes)})")
        self.step_length = settings.max_step_length or robot.reach.max_step_length
        self.comfortable_step = settings.comfortable_step or 0.5 * robot.reach.max_step_length
        self.max_tilt = settings.max_tilt or math.radians(30.0)
        self.left_of = [pair for pair in LEFT_OF.get(robot.name, ()) if set(pair) <= set(self.gait)]
        self.ahead_of = [pair for pair in AHEAD_OF.get(robot.name, ()) if set(pair) <= set(self.gait)]
        self._vertices = {name: reach.polytopes[name].vertices() for name in self.gait}
        self._outer_cache: dict[tuple, np.ndarray] = {}
        self.com_offset = np.mean([reach.polytopes[name].center for name in self.gait], axis=0)  # where the cost pulls the CoM, in the heading frame [m]

    # --- geometry ---------------------------------------------------------------

    def _corners(self, effector: str) -> np.ndarray:
        config = self.robot.effectors[effector]
        return config.points_in_contact_frame

    def _inner_edges(self, surface: Surface, effector: str, rotation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Edges of ``surface`` pulled in so that the effector's sole, rotated, fits with the margin."""
        g, h = surface.edge_inequalities
        corners_world = self._corners(effector) @ rotation.T
        return g, h - (corners_world @ g.T).max(axis=0) - self.settings.sole_margin

    def _start_surface(self, terrain: Terrain, patch: ContactPatch) -> int:
        for index in terrain.for_effector(patch.effector):
            if terrain.surfaces[index].contains(patch.position_world, tolerance=2e-3):
                return index
        raise PlanningError("start_off_terrain", f"the start contact of '{patch.effector}' at "
                            f"{np.round(patch.position_world, 3).tolist()} is on no surface it may use",
                            effector=patch.effector)

    def _yaws(self, start_yaw: float, goal_yaw: float, count: int) -> np.ndarray:
        turn = math.remainder(goal_yaw - start_yaw, 2 * math.pi)
        progress = np.minimum(np.arange(1, count + 1) * self.settings.max_turn, abs(turn))
        return start_yaw + math.copysign(1.0, turn) * progress

    # --- planning -----------------------------------------------------------------

    def plan(self, terrain: Terrain, start: Sequence[ContactPatch], goal_xy: Sequence[float],
             goal_yaw: float | None = None) -> ContactPlanResult:
        """Plan from the ``start`` contacts to a stance centred on ``goal_xy`` [m].

        Stage 1 chooses the surfaces (MILP, reach outer-bounded in the heading
        frame); stage 2 places the footholds and CoMs on them with the exact
        reach in each contact's tilted frame (a small MILP: only the sole
        overlap binaries are left). A choice stage 2 cannot place is cut off
        and stage 1 runs again, ``max_attempts`` times at most.

        Args:
            terrain: Validated terrain.
            start: The contacts the robot stands on (each gait effector once).
            goal_xy: Goal (x, y) of the final stance's centre [m].
            goal_yaw: Final heading [rad]; None: the start's.

        Raises:
            PlanningError: Infeasible, start off the terrain, or the solver gave no verdict.
        """
        begin = time.perf_counter()
        context = self._context(terrain, start, goal_xy, goal_yaw)
        cuts: list[list[int]] = []
        milp_s = 0.0
        for _ in range(self.settings.max_attempts):
            program, var = self._build(context, context.allowed, exact=False, cuts=cuts)
            x, seconds = self._solve(program, context.count)
            milp_s += seconds
            if x is None:
                raise PlanningError("infeasible", f"no plan reaches the goal {np.round(context.goal, 3).tolist()} "
                                    f"within {context.count} steps (a gap or a rise beyond reach, or a goal off "
                                    "the terrain)", context.count)
            moved = int(round(x[var.moves].sum()))
            chosen = [max(var.b[j], key=lambda i: x[var.b[j][i]]) for j in range(moved)]
            program, var = self._build(context, [[i] for i in chosen], exact=True, cuts=[])
            x, seconds = self._solve(program, moved)
            milp_s += seconds
            if x is not None:
                steps = tuple(PlannedStep(context.mover[j], ContactPatch(
                    context.mover[j], x[var.p[j]].copy(), var.rotation[j][i], terrain.surfaces[i].friction), i,
                    x[var.c[j]].copy()) for j, i in enumerate(chosen))
                return ContactPlanResult(self.robot.name, tuple(context.start[n] for n in self.gait), steps,
                                         self.settings.timing, time.perf_counter() - begin, milp_s,
                                         float(program.cost_of(x)), len(cuts) + 1)
            cuts.append(chosen)
        raise PlanningError("infeasible", f"the {len(cuts)} best surface choices towards "
                            f"{np.round(context.goal, 3).tolist()} leave some support without a CoM the "
                            "proxy reaches in the contacts' tilted frames", context.count)

    def _solve(self, program: _Program, steps: int) -> tuple[np.ndarray | None, float]:
        begin = time.perf_counter()
        result = program.solve(self.settings.time_limit, self.settings.mip_gap)
        seconds = time.perf_counter() - begin
        if result.status == 2:
            return None, seconds
        if result.x is None:
            raise PlanningError("solver", f"HiGHS stopped without a plan: {result.message}", steps)
        return result.x, seconds

    def _context(self, terrain: Terrain, start: Sequence[ContactPatch], goal_xy: Sequence[float],
                 goal_yaw: float | None) -> "_Context":
        by_name = {p.effector: p for p in start}
        missing = [name for name in self.gait if name not in by_name]
        if missing:
            raise PlanningError("bad_start", f"the start has no contact for {', '.join(missing)}", effector=missing[0])
        goal = np.asarray(goal_xy, float).reshape(-1)[:2]
        if goal.shape != (2,) or not np.all(np.isfinite(goal)):
            raise PlanningError("bad_goal", f"the goal must be a finite (x, y), got {goal_xy!r}")
        start_surface = {name: self._start_surface(terrain, by_name[name]) for name in self.gait}
        start_yaw = float(np.mean([yaw_of(by_name[name].rotation_world) for name in self.gait]))
        yaws = self._yaws(start_yaw, start_yaw if goal_yaw is None else float(goal_yaw), self.settings.max_steps)
        usable = {}
        for name in self.gait:
            usable[name] = [i for i in terrain.for_effector(name)
                            if math.acos(min(1.0, terrain.surfaces[i].normal_world[2])) <= self.max_tilt + 1e-9]
            if not usable[name]:
                raise PlanningError("no_surface", f"'{name}' may use no surface of the terrain "
                                    f"(effectors and tilt <= {math.degrees(self.max_tilt):.0f} deg)", effector=name)
        feet = len(self.gait)
        mover = [self.gait[j % feet] for j in range(self.settings.max_steps)]
        step_xy = 0.95 * self.step_length  # room for the rise inside the 3D step length
        allowed = []
        for j, name in enumerate(mover):
            origin = by_name[name].position_world
            reach_xy = (j // feet + 1) * step_xy  # how far this effector may have got by step j
            candidates = []
            for i in usable[name]:
                surface = terrain.surfaces[i]
                radius = np.linalg.norm(surface.vertices_world[:, :2] - surface.centroid_world[:2], axis=1).max()
                if np.linalg.norm(surface.centroid_world[:2] - origin[:2]) - radius <= reach_xy:
                    candidates.append(i)
            allowed.append(candidates)
        centre = np.mean([by_name[name].position_world[:2] for name in self.gait], axis=0)
        way = goal - centre
        way = way / np.linalg.norm(way) if np.linalg.norm(way) > 1e-9 else np.array([math.cos(yaws[-1]), math.sin(yaws[-1])])
        # a surface's place along the way: the projection of its farthest-back point
        rank = {i: float((terrain.surfaces[i].vertices_world[:, :2] @ way).min()) for i in range(len(terrain.surfaces))}
        return _Context(terrain, by_name, start_surface, usable, goal, yaws, mover, allowed, self.settings.max_steps,
                        way, rank)

    def _outer(self, name: str, yaw: float, terrain: Terrain, usable: Sequence[int]) -> np.ndarray:
        """Offsets h (F,) of the polytope bounding R P for every tilt R of the
        usable surfaces, in the heading frame (stage 1's reach) [m]."""
        key = (name, round(yaw, 6), tuple(usable), id(terrain))
        if key not in self._outer_cache:
            c, s = math.cos(yaw), math.sin(yaw)
            to_heading = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
            vertices = self._vertices[name]
            normals = self.reach.polytopes[name].normals
            tilted = [to_heading @ surface_rotation(terrain.surfaces[i].normal_world, yaw) for i in usable]
            self._outer_cache = {k: v for k, v in self._outer_cache.items() if k[3] == id(terrain)}
            self._outer_cache[key] = np.max([(vertices @ r.T @ normals.T).max(axis=0) for r in tilted], axis=0)
        return self._outer_cache[key]

    def _build(self, ctx: "_Context", allowed: Sequence[Sequence[int]], exact: bool,
               cuts: Sequence[Sequence[int]]) -> tuple[_Program, "_Variables"]:
        """The MILP over ``len(allowed)`` steps: ``exact`` reach (one surface
        per step) or stage 1's outer reach; steps may stay put unless ``exact``."""
        s = self.settings
        terrain, by_name, feet = ctx.terrain, ctx.start, len(self.gait)
        count = len(allowed)
        mover, yaws = ctx.mover[:count], ctx.yaws[:count]
        prog = _Program()
        p = [prog.add(3) for _ in range(count)]
        c = [prog.add(3) for _ in range(count)]
        moves = prog.add(count, low=1.0 if exact else 0.0, binary=True)
        b: list[dict[int, int]] = []
        rotation: list[dict[int, np.ndarray]] = []
        for j in range(count):
            name = mover[j]
            rotation.append({i: surface_rotation(terrain.surfaces[i].normal_world, yaws[j]) for i in allowed[j]})
            b.append({i: int(prog.add(1, binary=True)[0]) for i in allowed[j]})
            prog.row([(var, 1.0) for var in b[j].values()], 1.0, 1.0)
            # foothold on the chosen surface, the sole inside (convex-hull form)
            pieces = {i: prog.add(3) for i in allowed[j]}
            for axis in range(3):
                prog.row([(p[j][axis], 1.0)] + [(piece[axis], -1.0) for piece in pieces.values()], 0.0, 0.0)
            for i, piece in pieces.items():
                surface = terrain.surfaces[i]
                g, h = self._inner_edges(surface, name, rotation[j][i])
                for row, bound in zip(g, h):
                    prog.row([(piece[a], row[a]) for a in range(3)] + [(b[j][i], -bound)], -np.inf, 0.0)
                prog.row([(piece[a], surface.normal_world[a]) for a in range(3)] + [(b[j][i], -surface.offset)],
                         0.0, 0.0)
        for j in range(count - 1):  # steps that stay put come last
            prog.row([(moves[j], 1.0), (moves[j + 1], -1.0)], 0.0, np.inf)
        for cut in cuts:  # a surface choice stage 2 could not place
            n = len(cut)
            terms = [(b[j][i], 1.0) for j, i in enumerate(cut) if i in b[j]]
            if len(terms) == n:
                prog.row(terms + ([(moves[n], -1.0)] if n < count else []), -np.inf, n - 1)
        big = 1.05 * self.step_length  # a step's own length bounds it
        step_xy = 0.95 * self.step_length
        apothem = step_xy * math.cos(math.pi / 8)  # the octagon inside the circle of radius step_xy
        for j in range(count):
            name = mover[j]
            before = j - feet
            origin = by_name[name].position_world
            previous = [(p[before][a], -1.0) for a in range(3)] if before >= 0 else []
            shift = np.zeros(3) if before >= 0 else origin
            # a step that stays put keeps the placement and the surface
            for axis in range(3):
                prev = previous[axis:axis + 1]
                prog.row([(p[j][axis], 1.0), (moves[j], -big)] + prev, -np.inf, shift[axis])
                prog.row([(p[j][axis], 1.0), (moves[j], big)] + prev, shift[axis], np.inf)
            for i, var in b[j].items():
                if before < 0:
                    same = 1.0 if i == ctx.start_surface[name] else 0.0
                    prog.row([(var, 1.0), (moves[j], -1.0)], -np.inf, same)
                    prog.row([(var, 1.0), (moves[j], 1.0)], same, np.inf)
                else:
                    old = [(b[before][i], -1.0)] if i in b[before] else []
                    prog.row([(var, 1.0), (moves[j], -1.0)] + old, -np.inf, 0.0)
                    prog.row([(var, 1.0), (moves[j], 1.0)] + old, 0.0, np.inf)
            heading = np.array([math.cos(yaws[j]), math.sin(yaws[j]), 0.0])
            side = np.array([-heading[1], heading[0], 0.0])
            # no step back: neither along the way to the goal nor in the surfaces' order along it
            prog.row([(p[j][a], ctx.way[a]) for a in range(2)] + [(var, -ctx.way[a]) for a, (var, _) in
                                                                  enumerate(previous[:2])],
                     float(ctx.way @ shift[:2]) - s.back_step, np.inf)
            if before >= 0:
                prog.row([(var, ctx.rank[i]) for i, var in b[j].items()]
                         + [(var, -ctx.rank[i]) for i, var in b[before].items()], -s.back_step, np.inf)
            for direction in (heading, side, (heading + side) / math.sqrt(2), (heading - side) / math.sqrt(2)):
                terms = [(p[j][a], direction[a]) for a in range(3)] + \
                    [(var, -direction[a]) for a, (var, _) in enumerate(previous)]
                offset = float(direction @ shift)
                prog.row(terms, offset - apothem, offset + apothem)
            length = prog.add(3, 0.0)  # |step| along x, y, z (L1 cost)
            for axis in range(3):
                terms = [(p[j][axis], 1.0)] + previous[axis:axis + 1]
                prog.row(terms + [(length[axis], -1.0)], -np.inf, shift[axis])
                prog.row(terms + [(length[axis], 1.0)], shift[axis], np.inf)
                prog.cost[length[axis]] = s.weight_length
            excess = prog.add(1, 0.0)[0]  # what the step's L1 length has beyond a comfortable step
            prog.row([(var, 1.0) for var in length] + [(excess, -1.0)], -np.inf, self.comfortable_step)
            prog.cost[excess] = s.weight_excess
            prog.cost[moves[j]] = s.weight_step

        for j in range(count):
            heading = np.array([math.cos(yaws[j]), math.sin(yaws[j]), 0.0])
            side = np.array([-heading[1], heading[0], 0.0])
            last = {name: max((k for k in range(j + 1) if mover[k] == name), default=-1) for name in self.gait}
            for name, k in last.items():
                polytope = self.reach.polytopes[name]
                if k < 0:  # the start contact: its own frame
                    rows, bounds = polytope.normals @ by_name[name].rotation_world.T, polytope.offsets
                    fixed = by_name[name].position_world
                    for row, bound in zip(rows, bounds):
                        prog.row([(c[j][a], row[a]) for a in range(3)], -np.inf, bound + row @ fixed)
                    continue
                if exact:
                    (i, r), = rotation[k].items()
                    rows, bounds = polytope.normals @ r.T, polytope.offsets
                else:
                    cy, sy = math.cos(yaws[k]), math.sin(yaws[k])
                    to_world = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
                    rows = polytope.normals @ to_world.T
                    bounds = self._outer(name, yaws[k], terrain, ctx.usable[name])
                for row, bound in zip(rows, bounds):
                    prog.row([(c[j][a], row[a]) for a in range(3)] + [(p[k][a], -row[a]) for a in range(3)],
                             -np.inf, bound)
            # no crossing, no overlap, between the effectors in contact after step j
            for pair, axis, planar in [(pair, side, True) for pair in self.left_of] + \
                    [(pair, heading, False) for pair in self.ahead_of]:
                terms, constant = self._difference(pair, last, p, by_name, axis)
                if not terms:
                    continue
                prog.row(terms, s.min_lateral - constant, np.inf)
                if planar and self.robot.effectors[pair[0]].kind == "planar":
                    self._no_overlap(prog, pair, terms, constant, last, p, by_name, heading)
            # the CoM near its support's centre at the proxy's height (L1 cost)
            offset = self.com_offset[0] * heading + self.com_offset[1] * side + np.array([0, 0, self.com_offset[2]])
            slack = prog.add(3, 0.0)
            for axis in range(3):
                terms = [(c[j][axis], 1.0)]
                constant = offset[axis]
                for name, k in last.items():
                    if k >= 0:
                        terms.append((p[k][axis], -1.0 / feet))
                    else:
                        constant += by_name[name].position_world[axis] / feet
                prog.row(terms + [(slack[axis], -1.0)], -np.inf, constant)
                prog.row(terms + [(slack[axis], 1.0)], constant, np.inf)
                prog.cost[slack[axis]] = s.weight_com
        # the goal: the final stance's centre
        for axis in range(2):
            terms, constant = [], 0.0
            for name in self.gait:
                k = max((k for k in range(count) if mover[k] == name), default=-1)
                if k >= 0:
                    terms.append((p[k][axis], 1.0 / feet))
                else:
                    constant += by_name[name].position_world[axis] / feet
            prog.row(terms, ctx.goal[axis] - s.goal_tolerance - constant, ctx.goal[axis] + s.goal_tolerance - constant)
        return prog, _Variables(p, c, moves, b, rotation)

    @staticmethod
    def _difference(pair: tuple[str, str], last: Mapping[str, int], p, by_name, axis: np.ndarray):
        """Terms and constant of (p_first - p_second) . axis [m] after a step."""
        terms, constant = [], 0.0
        for name, sign in zip(pair, (1.0, -1.0)):
            if last[name] >= 0:
                terms += [(p[last[name]][a], sign * axis[a]) for a in range(3)]
            else:
                constant += sign * float(axis @ by_name[name].position_world)
        return terms, constant

    def _no_overlap(self, prog: _Program, pair: tuple[str, str], lateral_terms, lateral_constant: float,
                    last: Mapping[str, int], p, by_name, heading: np.ndarray) -> None:
        """Two soles apart sideways, or ahead, or behind (one of three binaries)."""
        s = self.settings
        first, second = (self.robot.effectors[name] for name in pair)
        wide = first.half_width + second.half_width + s.sole_gap
        long = first.half_length + second.half_length + s.sole_gap
        big = 2.0 * self.step_length  # two effectors in contact are closer than two steps
        choice = prog.add(3, binary=True)
        prog.row([(v, 1.0) for v in choice], 1.0, np.inf)
        prog.row(list(lateral_terms) + [(choice[0], -big)], wide - lateral_constant - big, np.inf)
        terms, constant = self._difference(pair, last, p, by_name, heading)
        prog.row(terms + [(choice[1], -big)], long - constant - big, np.inf)
        prog.row(terms + [(choice[2], big)], -np.inf, -long - constant + big)


@dataclass
class _Context:
    """What both stages of one plan() share."""

    terrain: Terrain
    start: dict[str, ContactPatch]
    start_surface: dict[str, int]
    usable: dict[str, list[int]]
    goal: np.ndarray
    yaws: np.ndarray
    mover: list[str]
    allowed: list[list[int]]
    count: int
    way: np.ndarray
    rank: dict[int, float]


@dataclass
class _Variables:
    """Column indices of a built program."""

    p: list[np.ndarray]
    c: list[np.ndarray]
    moves: np.ndarray
    b: list[dict[int, int]]
    rotation: list[dict[int, np.ndarray]]
