"""Contact planner for a biped: which surface each step uses and where on it.

Two stages (``docs/contact_planning.md`` says why not SL1M's single MILP):

1. **Selection**, a search over sampled footholds. Every surface an
   effector may use is sampled on a grid of ``spacing`` inside its polygon
   shrunk by the sole (plus the shrunk polygon's centre). A double support
   (p_a, p_b) is admitted when p_a - p_b lies in the support-function bound,
   along the proxy polytopes' facet directions, of R_b P_b - R_a P_a: a
   necessary condition for a CoM in both tilted proxy polytopes
   (:mod:`.reach`). The feet alternate (the gait's order); a step is at most
   ``max_step_length`` long, never back along the way to the goal, never
   crossing (left stays left by ``min_lateral``) nor overlapping the other
   sole. A min-plus dynamic program over (right foothold, left foothold)
   finds the cheapest sequence of supports that ends with the stance
   centred on the goal: each step costs ``weight_step`` plus ``weight_excess``
   per metre beyond ``comfortable_step``.
2. **Placement**, a linear program (HiGHS) on the chosen surfaces: the
   footholds move continuously on their polygons; one CoM per support lies
   in the exact proxy polytope of every contact in that contact's tilted
   frame (as the OCP's proxy term reads it: x = R^T (c - p)); step length
   (an octagon), no crossing, no overlap (on the side the search chose),
   goal within ``goal_tolerance``. Cost: L1 step lengths, their part beyond
   the comfortable step, and each CoM's L1 distance from its support's
   centre at the proxy's mean height. If no placement exists the search runs
   again with the pair test tightened by ``tighten`` [m], ``max_attempts`` times.

Orientations are fixed per step (yaw from the start's towards the goal's,
at most ``max_turn`` per step; roll and pitch from the surface's normal).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np
from scipy import sparse
from scipy.optimize import Bounds, LinearConstraint, milp

from centroidal_lpg.contacts import (ContactPatch, ContactSequence, Step, expand_steps, rotation_from_rpy,
                                     validate_sequence)
from centroidal_lpg.exceptions import LpgError
from centroidal_lpg.robot import RobotConfig, load_robot_config

from .reach import RobotReach
from .terrain import Surface, Terrain

GAITS = {"talos": ("right_sole", "left_sole")}
"""Default stepping order per robot (the hand-written scenarios': right foot first)."""
LEFT_OF = {"talos": ("left_sole", "right_sole")}
"""(left, right) effectors that must not cross."""


class PlanningError(LpgError):
    """No contact plan.

    Attributes:
        reason: ``infeasible`` (no plan within ``steps`` steps: a gap too
            wide, a step too high, a goal off the terrain), ``start_off_terrain``,
            ``no_surface`` (an effector may use no surface), ``bad_start``,
            ``bad_goal``, ``solver`` (HiGHS stopped without a verdict).
        detail: Explanation for people.
        steps: Most steps the search tried (0 when it did not run).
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
        max_steps: Most steps of a plan.
        max_step_length: Longest step [m]; 0: 0.95 x the robot's
            ``reach.max_step_length`` (room for the rounding of contact_sequence's check).
        comfortable_step: L1 step length without extra cost [m]; 0: two thirds of
            the robot's ``reach.max_step_length`` (TALOS: 0.8 m).
        spacing: Grid of the sampled footholds of the search [m].
        goal_tolerance: Largest |x|, |y| offset of the final stance's centre from the goal [m].
        sole_margin: Clearance of the sole's edges inside a polygon [m].
        min_lateral: Least sideways distance of the left foot from the right one [m].
        sole_gap: Least clearance between the two soles [m].
        back_step: Farthest a foot may step back along the way to the goal [m].
        max_turn: Largest yaw change per step [rad].
        max_tilt: Steepest surface a foot may use [rad] (the proxy's learning rule kept 30 deg).
        weight_step: Cost of one step [-].
        weight_length: Cost of a step's L1 length (placement) [1/m].
        weight_excess: Cost of a step's length beyond ``comfortable_step`` [1/m].
        comfortable_rise: Height a step climbs or descends without extra cost [m].
        weight_rise: Cost of a step's height change beyond ``comfortable_rise`` (search) [1/m].
        weight_com: Cost of a support's CoM L1 distance to its centre (placement) [1/m].
        weight_level: Cost of the final stance's height difference between the feet (search) [1/m].
        weight_clearance: Reward of a sole's clearance inside its polygon beyond the margin (placement) [1/m].
        max_clearance: Clearance beyond which there is no more reward [m].
        tighten: Shrink of the search's pair test per failed placement [m].
        max_attempts: Searches before the plan is infeasible.
        time_limit: HiGHS time limit of the placement [s].
        timing: Phase durations of the output.
    """

    max_steps: int = 24
    max_step_length: float = 0.0
    comfortable_step: float = 0.0
    spacing: float = 0.1
    goal_tolerance: float = 0.1
    sole_margin: float = 0.01
    min_lateral: float = 0.05
    sole_gap: float = 0.01
    back_step: float = 0.05
    max_turn: float = 0.3
    max_tilt: float = math.radians(30.0)
    weight_step: float = 0.1
    weight_length: float = 0.1
    weight_excess: float = 1.0
    comfortable_rise: float = 0.15
    weight_rise: float = 5.0
    weight_com: float = 1.0
    weight_level: float = 2.0
    weight_clearance: float = 10.0
    max_clearance: float = 0.05
    tighten: float = 0.05
    max_attempts: int = 3
    time_limit: float = 5.0
    timing: Timing = field(default_factory=Timing)


@dataclass(frozen=True)
class PlannedStep:
    """A contact the plan makes.

    Attributes:
        effector: Effector name.
        patch: Its placement (friction 0 = the robot's default).
        surface: Index of the surface in the terrain.
        com_world: CoM of the support after the touch-down [m], shape (3,).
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
        start_com_world: CoM of the start support the placement found [m], shape (3,).
        solve_s: Wall time of plan() [s].
        search_s: Wall time of the searches [s].
        placement_s: Wall time of the placement programs [s].
        attempts: Searches run.
    """

    robot: str
    start: tuple[ContactPatch, ...]
    steps: tuple[PlannedStep, ...]
    timing: Timing
    start_com_world: np.ndarray
    solve_s: float
    search_s: float
    placement_s: float
    attempts: int

    def to_sequence(self, plan_id: int = 0) -> ContactSequence:
        """The timed, validated contact sequence (the compact form expanded and
        checked as ``contact_sequence`` does; frictions 0 become the robot's).

        Raises:
            PlanError: What ``validate_sequence`` refuses.
        """
        t = self.timing
        steps = [Step(s.effector, s.patch, t.swing, t.support) for s in self.steps]
        config = load_robot_config(self.robot)
        return validate_sequence(expand_steps(self.robot, self.start, steps, t.initial, t.final, plan_id),
                                 tuple(config.effectors), config.reach, config.default_friction)

    def to_scenario_dict(self, name: str = "planned") -> dict[str, Any]:
        """The plan in the scenario YAML's compact form (``centroidal_lpg.scenario``)."""
        def placement(patch: ContactPatch) -> dict[str, Any]:
            out: dict[str, Any] = {"xyz": (np.round(patch.position_world, 6) + 0.0).tolist(),  # + 0.0: no -0.0
                                   "rpy": (np.round(rpy_of(patch.rotation_world), 6) + 0.0).tolist()}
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


@dataclass(frozen=True)
class _Footholds:
    """The sampled footholds of one effector (index 0: where it stands).

    Attributes:
        positions: Foothold positions [m], shape (K, 3).
        surfaces: Surface index of each, shape (K,).
        support: max_x d . R x over the effector's proxy polytope P, per facet direction d [m], shape (K, F).
        support_neg: The same for -d [m], shape (K, F).
    """

    positions: np.ndarray
    surfaces: np.ndarray
    support: np.ndarray
    support_neg: np.ndarray


class _Program:
    """A sparse linear program under construction (rows low <= A x <= high)."""

    def __init__(self) -> None:
        self.size = 0
        self.lower: list[float] = []
        self.upper: list[float] = []
        self.cost: list[float] = []
        self.rows: list[int] = []
        self.cols: list[int] = []
        self.vals: list[float] = []
        self.row_low: list[float] = []
        self.row_high: list[float] = []

    def add(self, count: int, low: float = -np.inf) -> np.ndarray:
        index = np.arange(self.size, self.size + count)
        self.size += count
        self.lower += [low] * count
        self.upper += [np.inf] * count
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

    def block(self, cols: np.ndarray, vals: np.ndarray, low: np.ndarray, high: np.ndarray) -> None:
        """Rows low <= vals[r] . x[cols[r]] <= high, vectorised; cols, vals shape (R, m)."""
        first = len(self.row_low)
        count, width = vals.shape
        self.rows.extend(np.repeat(np.arange(first, first + count), width).tolist())
        self.cols.extend(np.asarray(cols).reshape(-1).tolist())
        self.vals.extend(np.asarray(vals, float).reshape(-1).tolist())
        self.row_low.extend(np.broadcast_to(low, (count,)).tolist())
        self.row_high.extend(np.broadcast_to(high, (count,)).tolist())

    def solve(self, time_limit: float):
        matrix = sparse.csr_array((self.vals, (self.rows, self.cols)), shape=(len(self.row_low), self.size))
        return milp(np.array(self.cost), bounds=Bounds(np.array(self.lower), np.array(self.upper)),
                    constraints=LinearConstraint(matrix, np.array(self.row_low), np.array(self.row_high)),
                    options={"time_limit": time_limit, "presolve": True})


class SurfacePlanner:
    """Plans footholds for a biped on a terrain towards a goal (see the module docstring).

    Args:
        robot: The robot's config (effectors, soles, reach limits).
        reach: The proxy polytopes of its effectors.
        settings: Planner settings.

    Raises:
        ValueError: The robot has no two-effector gait here, or the proxy no polytope for it.
    """

    def __init__(self, robot: RobotConfig, reach: RobotReach, settings: PlannerSettings = PlannerSettings()) -> None:
        if robot.name not in GAITS:
            raise ValueError(f"no biped gait for robot '{robot.name}' (have {sorted(GAITS)})")
        self.robot = robot
        self.reach = reach
        self.settings = settings
        self.gait = GAITS[robot.name]
        self.left, self.right = LEFT_OF[robot.name]
        for name in self.gait:
            if name not in reach.polytopes:
                raise ValueError(f"no reach polytope for '{name}' (the proxy has {sorted(reach.polytopes)})")
        self.step_length = settings.max_step_length or 0.95 * robot.reach.max_step_length
        self.comfortable_step = settings.comfortable_step or 2.0 / 3.0 * robot.reach.max_step_length
        self.directions = reach.polytopes[self.gait[0]].normals
        self._vertices = {name: reach.polytopes[name].vertices() for name in self.gait}
        self.com_offset = np.mean([reach.polytopes[name].center for name in self.gait], axis=0)

    # --- geometry ---------------------------------------------------------------

    def _inner_edges(self, surface: Surface, effector: str, rotation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Edges (G, h') of ``surface`` pulled in so that the sole, rotated, fits with the margin."""
        g, h = surface.edge_inequalities
        corners_world = self.robot.effectors[effector].points_in_contact_frame @ rotation.T
        return g, h - (corners_world @ g.T).max(axis=0) - self.settings.sole_margin

    def _support(self, effector: str, rotation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """max over P's vertices v of d . R v and of -d . R v, per direction d, (F,) each [m]."""
        projected = self._vertices[effector] @ (self.directions @ rotation).T
        return projected.max(axis=0), (-projected).max(axis=0)

    def _sample(self, terrain: Terrain, effector: str, usable: Sequence[int], start: ContactPatch,
                start_surface: int, yaw: float) -> _Footholds:
        """Footholds of ``effector``: where it stands, then a grid on every usable surface."""
        positions, surfaces = [start.position_world[None]], [start_surface]
        supports = [self._support(effector, start.rotation_world)]
        spacing = self.settings.spacing
        for index in usable:
            surface = terrain.surfaces[index]
            rotation = surface_rotation(surface.normal_world, yaw)
            g, h = self._inner_edges(surface, effector, rotation)
            u, v = rotation[:, 0], rotation[:, 1]
            centre = surface.centroid_world
            a = (surface.vertices_world - centre) @ u
            b = (surface.vertices_world - centre) @ v
            grid_a = np.arange(math.floor(a.min() / spacing), math.ceil(a.max() / spacing) + 1) * spacing
            grid_b = np.arange(math.floor(b.min() / spacing), math.ceil(b.max() / spacing) + 1) * spacing
            aa, bb = np.meshgrid(grid_a, grid_b, indexing="ij")
            points = centre + aa.reshape(-1, 1) * u + bb.reshape(-1, 1) * v
            points = np.vstack([points, centre, self._corners(g, h, centre, u, v)])  # small stones too
            inside = points[np.all(points @ g.T <= h + 1e-9, axis=1)]
            positions.append(inside)
            surfaces += [index] * len(inside)
            supports += [self._support(effector, rotation)] * len(inside)
        return _Footholds(np.vstack(positions), np.array(surfaces), np.array([a for a, _ in supports]),
                          np.array([b for _, b in supports]))

    @staticmethod
    def _corners(g: np.ndarray, h: np.ndarray, centre: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Vertices of the shrunk polygon {G p <= h} in the plane centre + a u + b v [m], shape (K, 3)."""
        g2 = np.stack([g @ u, g @ v], axis=1)
        h2 = h - g @ centre
        first, second = np.triu_indices(len(g2), 1)
        a, b, c, d = g2[first, 0], g2[first, 1], g2[second, 0], g2[second, 1]
        det = a * d - b * c
        keep = np.abs(det) > 1e-9  # every pair of edge lines that cross, by Cramer's rule
        det = np.where(keep, det, 1.0)
        ab = np.stack([(h2[first] * d - b * h2[second]) / det, (a * h2[second] - h2[first] * c) / det], axis=1)[keep]
        ab = ab[np.all(ab @ g2.T <= h2 + 1e-9, axis=1)]
        return centre + ab[:, :1] * u + ab[:, 1:] * v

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

        Args:
            terrain: Validated terrain.
            start: The contacts the robot stands on (each foot once, on a surface it may use).
            goal_xy: Goal (x, y) of the final stance's centre [m].
            goal_yaw: Final heading [rad]; None: the start's.

        Raises:
            PlanningError: Infeasible, a start off the terrain, a bad goal, or HiGHS gave no verdict.
        """
        begin = time.perf_counter()
        s = self.settings
        by_name = {p.effector: p for p in start}
        missing = [name for name in self.gait if name not in by_name]
        if missing:
            raise PlanningError("bad_start", f"the start has no contact for {', '.join(missing)}", effector=missing[0])
        goal = np.asarray(goal_xy, float).reshape(-1)
        if goal.shape != (2,) or not np.all(np.isfinite(goal)):
            raise PlanningError("bad_goal", f"the goal must be a finite (x, y) [m], got {goal_xy!r}")
        start_yaw = float(np.mean([yaw_of(by_name[name].rotation_world) for name in self.gait]))
        yaws = self._yaws(start_yaw, start_yaw if goal_yaw is None else float(goal_yaw), s.max_steps)
        footholds = {}
        for name in self.gait:
            usable = [i for i in terrain.for_effector(name)
                      if math.acos(min(1.0, terrain.surfaces[i].normal_world[2])) <= s.max_tilt + 1e-9]
            if not usable:
                raise PlanningError("no_surface", f"'{name}' may use no surface of the terrain (allowed "
                                    f"effectors, tilt <= {math.degrees(s.max_tilt):.0f} deg)", effector=name)
            footholds[name] = self._sample(terrain, name, usable, by_name[name],
                                           self._start_surface(terrain, by_name[name]), start_yaw)
        search_s = placement_s = 0.0
        for attempt in range(s.max_attempts):
            tic = time.perf_counter()
            path = self._search(footholds, goal, start_yaw, attempt * s.tighten)
            search_s += time.perf_counter() - tic
            if path is None:
                raise PlanningError("infeasible", f"no plan reaches the goal {np.round(goal, 3).tolist()} within "
                                    f"{s.max_steps} steps (a gap or a rise beyond reach, or a goal off the "
                                    "terrain)", s.max_steps)
            tic = time.perf_counter()
            placed = self._place(terrain, by_name, footholds, path, goal, yaws)
            placement_s += time.perf_counter() - tic
            if placed is not None:
                steps, start_com = placed
                return ContactPlanResult(self.robot.name, tuple(by_name[name] for name in self.gait), steps,
                                         s.timing, start_com, time.perf_counter() - begin, search_s, placement_s,
                                         attempt + 1)
        raise PlanningError("infeasible", f"{s.max_attempts} surface sequences towards "
                            f"{np.round(goal, 3).tolist()} leave a support without a CoM the proxy reaches "
                            "in the contacts' tilted frames", s.max_steps)

    def _search(self, footholds: dict[str, _Footholds], goal: np.ndarray, yaw: float,
                shrink: float) -> list[tuple[int, int]] | None:
        """Cheapest sequence of supports, as (right, left) foothold indices, the start first; None if none."""
        s = self.settings
        right, left = footholds[self.right], footholds[self.left]
        heading = np.array([math.cos(yaw), math.sin(yaw), 0.0])
        side = np.array([-heading[1], heading[0], 0.0])
        # pairs (r, l): a CoM in both tilted polytopes is possible (support functions), no crossing or overlap
        lhs = right.positions @ self.directions.T - right.support_neg
        rhs = left.positions @ self.directions.T + left.support - shrink
        pair = np.all(lhs[:, None, :] <= rhs[None, :, :], axis=2)
        offset = left.positions[None, :, :] - right.positions[:, None, :]
        lateral, along = offset @ side, offset @ heading
        r_sole, l_sole = self.robot.effectors[self.right], self.robot.effectors[self.left]
        wide = r_sole.half_width + l_sole.half_width + s.sole_gap
        long = r_sole.half_length + l_sole.half_length + s.sole_gap
        pair &= lateral >= s.min_lateral
        pair &= (lateral >= wide) | (np.abs(along) >= long)
        pair &= np.linalg.norm(offset, axis=2) <= self.robot.reach.max_contact_separation
        centre = 0.5 * (left.positions[None, :, :2] + right.positions[:, None, :2])
        rise = np.abs(left.positions[None, :, 2] - right.positions[:, None, 2])
        # the final stance: centred on the goal, preferably level (at rest on one step, not astride two)
        at_goal = pair & np.all(np.abs(centre - goal) <= s.goal_tolerance, axis=2)
        final = np.where(at_goal, s.weight_level * rise, np.inf)
        way = goal - 0.5 * (left.positions[0, :2] + right.positions[0, :2])
        way = way / max(np.linalg.norm(way), 1e-9)

        apothem = self.step_length * math.cos(math.pi / 8)

        def step_cost(holds: _Footholds) -> np.ndarray:
            delta = holds.positions[None, :, :] - holds.positions[:, None, :]
            length = np.abs(delta).sum(axis=2)  # L1, as the placement's cost
            cost = s.weight_step + s.weight_excess * np.maximum(length - self.comfortable_step, 0.0) \
                + s.weight_rise * np.maximum(np.abs(delta[:, :, 2]) - s.comfortable_rise, 0.0)
            allowed = (length > 1e-6) & (delta[:, :, :2] @ way >= -s.back_step)
            for direction in (heading, side, (heading + side) / math.sqrt(2), (heading - side) / math.sqrt(2)):
                allowed &= np.abs(delta @ direction) <= apothem  # the placement's octagon
            return np.where(allowed, cost, np.inf)

        moves = {self.right: step_cost(right), self.left: step_cost(left)}
        cost = np.full(pair.shape, np.inf)
        cost[0, 0] = 0.0
        layers = [cost]
        best, best_layer = np.inf, -1
        for k in range(s.max_steps):
            mover = self.gait[k % 2]
            finite = np.isfinite(cost)
            if mover == self.right:  # new[r', l] = min_r cost[r, l] + move[r, r'], over the reached r
                rows = np.flatnonzero(finite.any(axis=1))
                cost = np.min(cost[rows, None, :] + moves[mover][rows, :, None], axis=0)
            else:  # new[r, l'] = min_l cost[r, l] + move[l, l'], over the reached l
                cols = np.flatnonzero(finite.any(axis=0))
                cost = np.min(cost[:, cols, None] + moves[mover][None, cols, :], axis=1)
            cost = np.where(pair, cost, np.inf)
            layers.append(cost)
            reached = (cost + final).min()
            if reached < best:
                best, best_layer = reached, k + 1
            if not np.isfinite(cost).any() or cost.min() >= best:
                break  # every step costs: no longer path is cheaper
        if best_layer < 0:
            return None
        state = np.unravel_index(np.argmin(layers[best_layer] + final), pair.shape)
        path = [(int(state[0]), int(state[1]))]
        for k in range(best_layer, 0, -1):
            r, l = path[-1]
            mover = self.gait[(k - 1) % 2]
            if mover == self.right:
                r = int(np.argmin(layers[k - 1][:, l] + moves[mover][:, r]))
            else:
                l = int(np.argmin(layers[k - 1][r, :] + moves[mover][:, l]))
            path.append((r, l))
        return path[::-1]

    def _place(self, terrain: Terrain, by_name: dict[str, ContactPatch], footholds: dict[str, _Footholds],
               path: list[tuple[int, int]], goal: np.ndarray,
               yaws: np.ndarray) -> tuple[tuple[PlannedStep, ...], np.ndarray] | None:
        """Footholds and CoMs on the path's surfaces (the LP), or None if there are none."""
        s = self.settings
        count = len(path) - 1
        mover = [self.gait[j % 2] for j in range(count)]
        holds = [footholds[self.right], footholds[self.left]]
        prog = _Program()
        p = [prog.add(3) for _ in range(count)]
        c = [prog.add(3) for _ in range(count + 1)]  # c[0]: the start support
        surface_of, rotation = [], []
        for j in range(count):
            side_index = 0 if mover[j] == self.right else 1
            surface = terrain.surfaces[int(holds[side_index].surfaces[path[j + 1][side_index]])]
            surface_of.append(int(holds[side_index].surfaces[path[j + 1][side_index]]))
            rotation.append(surface_rotation(surface.normal_world, yaws[j]))
            g, h = self._inner_edges(surface, mover[j], rotation[j])
            clearance = int(prog.add(1, 0.0)[0])  # beyond the margin, up to max_clearance (rewarded)
            prog.upper[clearance] = s.max_clearance
            prog.cost[clearance] = -s.weight_clearance
            for row, bound in zip(g, h):
                prog.row([(p[j][a], row[a]) for a in range(3)] + [(clearance, 1.0)], -np.inf, bound)
            prog.row([(p[j][a], surface.normal_world[a]) for a in range(3)], surface.offset, surface.offset)

        def position(name: str, last: int) -> tuple[list[tuple[int, float]], np.ndarray]:
            """(terms, constant) of a foot's position after step ``last`` (-1: the start)."""
            k = max((k for k in range(last + 1) if mover[k] == name), default=-1)
            return ([], by_name[name].position_world) if k < 0 else ([(int(v), 1.0) for v in p[k]], np.zeros(3))

        def along(terms_constant, direction: np.ndarray, sign: float = 1.0):
            terms, constant = terms_constant
            return [(v, sign * w * direction[a]) for a, (v, w) in enumerate(terms)], sign * float(direction @ constant)

        apothem = self.step_length * math.cos(math.pi / 8)  # an octagon inside the step-length circle
        for j in range(count):
            heading = np.array([math.cos(yaws[j]), math.sin(yaws[j]), 0.0])
            side = np.array([-heading[1], heading[0], 0.0])
            old = position(mover[j], j - 1)
            for direction in (heading, side, (heading + side) / math.sqrt(2), (heading - side) / math.sqrt(2)):
                terms, constant = along(old, direction, -1.0)
                prog.row([(p[j][a], direction[a]) for a in range(3)] + terms, -apothem - constant, apothem - constant)
            length = prog.add(3, 0.0)  # |step| along x, y, z
            for axis in range(3):
                terms = [(p[j][axis], 1.0)] + [(v, -1.0) for v, _ in old[0][axis:axis + 1]]
                shift = old[1][axis]
                prog.row(terms + [(length[axis], -1.0)], -np.inf, shift)
                prog.row(terms + [(length[axis], 1.0)], shift, np.inf)
                prog.cost[length[axis]] = s.weight_length
            excess = int(prog.add(1, 0.0)[0])
            prog.row([(int(v), 1.0) for v in length] + [(excess, -1.0)], -np.inf, self.comfortable_step)
            prog.cost[excess] = s.weight_excess
            # no crossing, and no overlap on the side the search chose
            left_terms, left_constant = along(position(self.left, j), side)
            right_terms, right_constant = along(position(self.right, j), side, -1.0)
            lateral_terms, lateral_constant = left_terms + right_terms, left_constant + right_constant
            prog.row(lateral_terms, s.min_lateral - lateral_constant, np.inf)
            r, l = path[j + 1]
            offset = footholds[self.left].positions[l] - footholds[self.right].positions[r]
            r_sole, l_sole = self.robot.effectors[self.right], self.robot.effectors[self.left]
            wide = r_sole.half_width + l_sole.half_width + s.sole_gap
            long = r_sole.half_length + l_sole.half_length + s.sole_gap
            if offset @ side >= wide:
                prog.row(lateral_terms, wide - lateral_constant, np.inf)
            else:
                left_terms, left_constant = along(position(self.left, j), heading)
                right_terms, right_constant = along(position(self.right, j), heading, -1.0)
                if offset @ heading >= 0:
                    prog.row(left_terms + right_terms, long - left_constant - right_constant, np.inf)
                else:
                    prog.row(left_terms + right_terms, -np.inf, -long - left_constant - right_constant)
        for j in range(count + 1):  # support j: after step j - 1 (j = 0: the start)
            heading = np.array([math.cos(yaws[max(j - 1, 0)]), math.sin(yaws[max(j - 1, 0)]), 0.0])
            side = np.array([-heading[1], heading[0], 0.0])
            centre_terms, centre_constant = [], np.zeros(3)
            for name in self.gait:
                k = max((k for k in range(j) if mover[k] == name), default=-1)
                polytope = self.reach.polytopes[name]
                frame = by_name[name].rotation_world if k < 0 else rotation[k]
                rows = polytope.normals @ frame.T  # A R^T: the CoM in the contact's tilted frame
                if k < 0:
                    prog.block(np.broadcast_to(c[j], rows.shape), rows, -np.inf,
                               polytope.offsets + rows @ by_name[name].position_world)
                else:
                    prog.block(np.broadcast_to(np.concatenate([c[j], p[k]]), (len(rows), 6)),
                               np.hstack([rows, -rows]), -np.inf, polytope.offsets)
                if k < 0:
                    centre_constant += by_name[name].position_world / 2
                else:
                    centre_terms.append(k)
            target = self.com_offset[0] * heading + self.com_offset[1] * side + np.array([0, 0, self.com_offset[2]])
            slack = prog.add(3, 0.0)
            for axis in range(3):
                terms = [(c[j][axis], 1.0)] + [(p[k][axis], -0.5) for k in centre_terms]
                constant = target[axis] + centre_constant[axis]
                prog.row(terms + [(slack[axis], -1.0)], -np.inf, constant)
                prog.row(terms + [(slack[axis], 1.0)], constant, np.inf)
                prog.cost[slack[axis]] = s.weight_com
        for axis in range(2):  # the goal: the final stance's centre
            terms, constant = [], 0.0
            for name in self.gait:
                k = max((k for k in range(count) if mover[k] == name), default=-1)
                if k < 0:
                    constant += by_name[name].position_world[axis] / 2
                else:
                    terms.append((p[k][axis], 0.5))
            prog.row(terms, goal[axis] - s.goal_tolerance - constant, goal[axis] + s.goal_tolerance - constant)
        result = prog.solve(s.time_limit)
        if result.status == 2:
            return None
        if result.x is None:
            raise PlanningError("solver", f"HiGHS stopped without a placement: {result.message}", count)
        x = result.x
        steps = tuple(PlannedStep(mover[j], ContactPatch(mover[j], x[p[j]].copy(), rotation[j],
                                                         terrain.surfaces[surface_of[j]].friction),
                                  surface_of[j], x[c[j + 1]].copy()) for j in range(count))
        return steps, x[c[0]].copy()
