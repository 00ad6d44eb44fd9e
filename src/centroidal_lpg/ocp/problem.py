"""The centroidal OCP (paper eq. 20) by multiple shooting.

Transcription (paper Sec. V-B):
    * N shooting intervals whose durations are parameters (see
      :mod:`.grid`); the structure is fixed, so nothing is rebuilt at run time;
    * controls are continuous and piecewise linear in time (first-order hold):
      a convex cone that holds at the nodes then holds on the whole interval,
      so cone constraints at the nodes are exact;
    * the node wrench omega_k = (F, tau_r) (weight units, torque about the
      window's reference point r) is carried in the shooting state
      ``X_k = (x_k, omega_k)``; the stage control is ``U_k = (f_k,
      omega_{k+1})`` with the node's point forces f_k (forces only): every
      stage couples only (X_k, U_k, X_{k+1}), the structure fatrop exploits,
      and the bilinear coupling c x F stays 6-wide however many contact
      points there are (a small, cheap Hessian); the point forces enter
      linearly through omega_k = A_k f_k and their own cones;
    * the dynamics are integrated exactly, better than the RK4 the paper
      asks for: with affine forces ddc is affine in time, so c is a cubic in
      closed form, and dL/dt = sum p_j x f_j - c x F is a quartic that
      Gauss-Legendre quadrature integrates exactly; ||ddc||^2 and ||dL||^2
      are integrated on the same nodes, and the proxy -log p(c) at the exact
      mid-interval CoM (or on the Gauss nodes, ``proxy_nodes``), so it is
      integrated along the motion (Sec. V-B e), not only at the nodes.

Constraints: continuity (gaps), x(0) = x0, cones at every node (Lorentz
cones of the point forces, or the quadratic CWC of the phases around the
node, for the last node also the phase that starts there when the window
ends on a switch; every cone with mu_eff = (1 - friction_margin) mu), zero
force for contacts that are not active on both sides of a node, ||L|| <= L_max at every
node but the first (``angular_momentum_limit``), and rest (dc = 0, L = 0,
with ``rest_centred`` the CoM over the final feet) from the end of the
sequence on (eq. 20e).

Which contacts a node has: those of its phase, ``ShootingGrid.phase_of_node``
(a switch node belongs to the phase it starts, the rule of
:meth:`~centroidal_lpg.contacts.ContactSequence.phase_index_at`); the
trajectory carries that index per knot for the messages.

Landing ramp (``OcpSettings.landing_ramp_s`` = T): at a node tau in [0, T)
after an effector's touch-down (``ContactSequence.landing_fractions``), the
landing contact carries at most the fraction rho = tau / T of the load, so its
force grows from 0 at the touch-down instead of stepping to its share:
    * wrench: the node wrench must lie in the quadratic CWC of the stance
      without the ramping contacts (and of the node's phase), and its point
      forces are the blend (1 - rho) f_stance + rho f_phase of the exact-cone
      least-norm distributions over the stance and over the whole phase (for
      several ramping contacts, nested blends with their own rho): an exact
      distribution of the same wrench in the cones, whose landing contact
      carries rho times its full share;
    * forces: the landing contact's point forces f_j enter the node wrench
      scaled by rho (its activity), and a row n . sum_j f_j <= n . F (F the
      node's total force) keeps what it carries, rho n . sum_j f_j, at most
      rho n . F; at rho = 0 (the touch-down node) it is inactive.
Either way the normal force a landing contact carries is 0 at its touch-down
and at most rho(tau) times the total (that of its full share, for the wrench)
along its normal, for every window: a receding horizon's node 0 at a
touch-down does not step. No ramp where the stance without the landing
contact would be empty (a contact swap with no other support).

Optional phase durations (``OcpSettings.duration_bounds``, eq. 20 Delta t_s):
a time scale s joins the shooting state, h_k = s_k h_nominal_k on the
intervals of a phase; s is carried unchanged from node to node inside a phase
and jumps by a control component ds at a phase switch, so the stages still
couple only (X_k, U_k, X_{k+1}); a path row at every node keeps s within the
bounds. The node times of the solution are the cumulative sums of the scaled
intervals. With ``keep_total_duration`` a second state tau accumulates the
time gained, sum (h_k - h_nominal_k), from tau_0 = 0 (a row of path_0) to
tau_N = 0 (a row of path_N). The landing ramp's fractions and the node
parameters come from the nominal grid, so the solution's forces (their
blends, their activities) are taken on it too; only its times are the
optimised ones.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import TYPE_CHECKING, Callable, Iterable, Sequence

import casadi as ca
import numpy as np

from ..contacts import ContactPatch, ContactPhase, ContactSequence
from ..dynamics import G0, STATE_SIZE
from ..exceptions import PlanError
from ..robot import RobotModel
from ..trajectory import CentroidalTrajectory
from .compiled import NativeFunction, compiled_library
from .derivatives import structured_hessian, structured_jacobian
from .grid import ShootingGrid, build_grid
from .proxy_term import load_proxy, log_likelihood_expression
from .settings import TUNED_ALPHA, OcpSettings

if TYPE_CHECKING:
    from ..cwc import ExactCwc
    from ..cwc.dual_newton import PaddedNewton

INF = np.inf
WARM_START_PUSH = 1e-9
"""ipopt's warm_start_*_push / _frac: how far a warm start is moved off its
bounds and its multipliers off 0 [-]; 1e-9 keeps the shifted iterate."""


@dataclass(frozen=True)
class EffectorSlot:
    """Where an effector's data sits in the OCP vectors.

    Attributes:
        name: Effector name.
        points_local: Contact points in the effector frame [m], shape (P, 3).
        force_offset: Index of its first force component in u (forces only).
    """

    name: str
    points_local: np.ndarray
    force_offset: int


@dataclass
class OcpSolution:
    """Result of one OCP solve.

    Attributes:
        trajectory: Centroidal trajectory on the shooting nodes.
        converged: The solver reported success.
        status: Solver return status.
        iterations: Solver iterations.
        solve_time_s: Wall time of the solve [s].
        cost: Total cost.
        term_values: Evaluates each cost term by name (``cost_terms``).
        max_gap: Largest continuity gap |X_{k+1} - F(X_k, w_k)|.
        grid: The shooting grid.
        primal: Decision vector (warm start of the next solve).
        dual_g: Constraint multipliers (warm start).
        control_nodes: Node controls u_k (weight units), shape (N+1, nu).
        wrench_reference: Point the node wrenches' torques are about [m].
        timings: Wall times of the solve's parts [s]: ``parameters_s`` (building
            the parameters and the warm start), ``solver_s``, ``trajectory_s``
            (the SI trajectory and its force distribution), ``total_s``.
        sequence: The contact sequence the trajectory follows: the one
            solved, or with optimised durations, that one with each phase's
            duration [s] replaced by the optimised one.
    """

    trajectory: CentroidalTrajectory
    converged: bool
    status: str
    iterations: int
    solve_time_s: float
    cost: float
    term_values: Callable[[], dict[str, float]] = field(repr=False, compare=False)
    max_gap: float
    grid: ShootingGrid
    primal: np.ndarray
    dual_g: np.ndarray
    control_nodes: np.ndarray
    wrench_reference: np.ndarray
    timings: dict[str, float] = field(default_factory=dict)
    sequence: ContactSequence | None = None

    @cached_property
    def cost_terms(self) -> dict[str, float]:
        """Each cost term by name (unweighted integrals x weight), evaluated
        on first use: a receding-horizon tick does not need them (0.2 ms)."""
        return self.term_values()


def nominal_com_height(robot: RobotModel) -> float:
    """CoM height above the soles (or feet) in the reference posture [m]."""
    q = robot.q_reference
    feet = [robot.transform_effector_to_world(q, name)[2, 3] for name, eff in robot.config.effectors.items()
            if eff.kind == "planar" or name.endswith("FOOT")]
    return float(robot.com(q)[2] - (np.mean(feet) if feet else 0.0))


def standing_com(phase: ContactPhase, height: float) -> np.ndarray:
    """CoM above the mean of the phase's contact positions at ``height`` [m]."""
    feet = [c.position_world for c in phase.contacts if "gripper" not in c.effector] \
        or [c.position_world for c in phase.contacts]
    centre = np.mean(feet, axis=0)
    return centre + np.array([0.0, 0.0, height])


def composite_inertia(robot: RobotModel) -> np.ndarray:
    """The robot's locked (composite rigid-body) inertia about its CoM in its
    reference posture [kg m^2], shape (3, 3) (Pinocchio ``ccrba``)."""
    import pinocchio as pin

    data = robot.model.createData()
    pin.ccrba(robot.model, data, robot.q_reference, np.zeros(robot.model.nv))
    return np.array(data.Ig.inertia)


def angular_momentum_limit(robot: RobotModel, settings: OcpSettings) -> float | None:
    """L_max = lambda_max(I_G) omega_max [kg m^2/s] of the bound ||L|| <= L_max
    (``OcpSettings.max_body_rate``); None without a bound."""
    if settings.max_body_rate is None:
        return None
    return float(np.linalg.eigvalsh(composite_inertia(robot))[-1] * settings.max_body_rate)


def rest_centre(sequence: ContactSequence) -> np.ndarray:
    """Where the CoM rests horizontally after the sequence [m], shape (2,): the
    mean of the final phase's foot positions (``standing_com``)."""
    return standing_com(sequence.phases[-1], 0.0)[:2]


def initial_state(sequence: ContactSequence, robot: RobotModel) -> np.ndarray:
    """At-rest state above the first phase's contacts: (c, 0, 0), shape (9,)."""
    x0 = np.zeros(STATE_SIZE)
    x0[:3] = standing_com(sequence.phases[0], nominal_com_height(robot))
    return x0


class CentroidalOcp:
    """Multiple-shooting centroidal OCP of a fixed size, built once.

    Args:
        robot: The robot (mass, effectors and their contact points).
        settings: Formulation, weights, transcription and solver options.
        intervals: Number of shooting intervals N (fixes the problem size).
        effectors: The effectors the problem can put in contact, in the
            robot's order whatever the order given; default all of the
            robot's. Fewer make a smaller problem: on Exp. 1 with forces, the
            feet alone have 24 force variables per node instead of 30.

    Raises:
        ValueError: ``effectors`` names an effector the robot does not have,
            or none.
    """

    def __init__(self, robot: RobotModel, settings: OcpSettings, intervals: int,
                 effectors: Sequence[str] | None = None) -> None:
        self.robot = robot
        self.settings = settings
        self.intervals = int(intervals)
        known = robot.config.effectors
        if effectors is not None:
            unknown = sorted(set(effectors) - set(known))
            if unknown or not effectors:
                raise ValueError(f"effectors {unknown or '[]'} are not a non-empty subset of the robot's "
                                 f"{sorted(known)}")
        self.slots: list[EffectorSlot] = []
        offset = 0
        for name, effector in known.items():
            if effectors is not None and name not in effectors:
                continue
            points = effector.points_in_contact_frame
            self.slots.append(EffectorSlot(name, points, offset))
            offset += 3 * len(points)
        self.force_size = offset if settings.control == "forces" else 0
        self.durations = settings.duration_bounds is not None
        self.keep_total = settings.keep_total_duration
        # with free durations: + the time scale s (and the time gained tau) in X, the jump ds in U
        self.stage_state_size = STATE_SIZE + 6 + self.durations + self.keep_total
        self.control_size = self.force_size + 6 + self.durations
        self.proxy = load_proxy(robot) if settings.weight_proxy > 0 else None
        self.momentum_limit = angular_momentum_limit(robot, settings)
        # per phase (cones: never cleared, a tuned one costs ~80 ms), per phase and window reference, ...
        self._cone_cache = _IdentityCache(capacity=None)
        self._exact_cones: dict[bytes, object] = {}
        self._node_parameter_cache = _IdentityCache()
        self._interval_columns = _IdentityCache()
        self._node_columns = _IdentityCache()
        self._node_contacts_cache = _IdentityCache(capacity=1024)
        self._stance_cache = _IdentityCache(capacity=1024)
        build_start = time.perf_counter()
        self._build()
        self.build_time_s = time.perf_counter() - build_start

    # ------------------------------------------------------------------ layout
    @cached_property
    def slot_names(self) -> tuple[str, ...]:
        """The effectors the problem can put in contact."""
        return tuple(slot.name for slot in self.slots)

    @property
    def interval_parameter_size(self) -> int:
        """Per interval: duration, reference point r, per effector (a, p, R);
        with free durations, last, the flags ``scaled`` (the interval belongs
        to a phase, not to the at-rest tail) and ``switch`` (its end is a
        phase switch, where s may jump)."""
        return 4 + 13 * len(self.slots) + 2 * self.durations

    @property
    def point_count(self) -> int:
        """Contact points over every effector."""
        return sum(len(s.points_local) for s in self.slots)

    @property
    def node_parameter_size(self) -> int:
        """Per node: forces: point positions - r (3P), per effector normal,
        mu and activity; wrench: two CWC slots (D, M) and null-space rows;
        last, the CoM's horizontal rest position (x, y) [m] and the rest flag
        (1 from the end of the sequence on)."""
        if self.settings.control == "forces":
            return 3 * self.point_count + 5 * len(self.slots) + 3
        if self.settings.wrench_cone == "linear":
            return 2 * 6 * self.settings.linear_cone_rows + 3
        return 2 * (6 + 36) + 36 + 3

    @cached_property
    def null_row_count(self) -> int:
        """Equality rows keeping the wrench in a degenerate cone's span; only
        robots whose every contact is a point can have such phases."""
        if self.settings.control == "forces":
            return 0
        effectors = self.robot.config.effectors
        return 0 if any(effectors[name].kind == "planar" for name in self.slot_names) else 6

    @cached_property
    def contact_constraint_size(self) -> int:
        """Path constraints of the contacts at one node."""
        if self.settings.control == "forces":
            return 6 + self.point_count + len(self.slots)
        if self.settings.wrench_cone == "linear":
            return 2 * self.settings.linear_cone_rows
        return 4 + self.null_row_count

    @property
    def momentum_rows(self) -> int:
        """1 with an angular-momentum bound (its row ||L||^2 / L_max^2 <= 1), else 0."""
        return int(self.momentum_limit is not None)

    @property
    def node_constraint_size(self) -> int:
        """Path constraints at one node: the contacts', the angular momentum's
        bound, then the time scale's bounds."""
        return self.contact_constraint_size + self.momentum_rows + self.durations

    def _node_equality_mask(self) -> list[bool]:
        if self.settings.control == "forces":
            mask = [True] * 6 + [False] * (self.point_count + len(self.slots))
        elif self.settings.wrench_cone == "linear":
            mask = [False] * (2 * self.settings.linear_cone_rows)
        else:
            mask = [False] * 4 + [True] * self.null_row_count
        mask += [False] * self.momentum_rows
        if self.durations:
            low, high = self.settings.duration_bounds
            mask.append(low == high)  # equal bounds as an inequality leave an interior point no interior
        return mask

    @staticmethod
    def step_length(h_nominal, scale, scaled):
        """Interval duration [s]: the nominal one, times the time scale on
        the intervals of a phase (``scaled`` = 1), not on the at-rest tail
        (CasADi expressions in the OCP, arrays in :meth:`retime`)."""
        return h_nominal * (1 + scaled * (scale - 1))

    # ------------------------------------------------------------------ build
    def _log_proxy(self, com: ca.SX, p_int: ca.SX) -> ca.SX:
        if self.proxy is None:
            return ca.SX(0)
        rotations, positions, active = [], [], []
        for index in range(len(self.slots)):
            base = 4 + 13 * index
            active.append(p_int[base])
            positions.append(p_int[base + 1:base + 4])
            rotations.append(ca.reshape(p_int[base + 4:base + 13], 3, 3))
        return log_likelihood_expression(self.proxy, [s.name for s in self.slots], com,
                                         rotations, positions, active, self.settings.proxy_mode)

    def _build(self) -> None:
        s = self.settings
        nx, nf, N = STATE_SIZE, self.force_size, self.intervals
        X = ca.SX.sym("X", self.stage_state_size)
        U = ca.SX.sym("U", self.control_size)
        p_int = ca.SX.sym("p_int", self.interval_parameter_size)
        h, reference = p_int[0], p_int[1:4]
        if self.durations:
            scale, scale_jump, switch = X[nx + 6], U[nf + 6], p_int[-1]
            h_nominal = h
            h = self.step_length(h, scale, p_int[-2])
        com0, velocity0, momentum0 = X[0:3], X[3:6], X[6:9]
        wrench0, wrench1 = X[9:15], U[nf:nf + 6]
        force0, torque0, force1, torque1 = wrench0[0:3], wrench0[3:6], wrench1[0:3], wrench1[3:6]
        gravity = ca.DM([0.0, 0.0, -G0])
        acceleration0 = G0 * force0 + gravity
        jerk = G0 * (force1 - force0) / ca.fmax(h, 1e-9)

        def com_at(t: ca.SX | float) -> ca.SX:
            # exact: ddc is affine in time on the interval
            return com0 + velocity0 * t + acceleration0 * t**2 / 2 + jerk * t**3 / 6

        # Gauss-Legendre: exact for dl/dt (degree 4 in t) and ||ddc||^2
        nodes, weights = np.polynomial.legendre.leggauss(s.quadrature_nodes)
        nodes, weights = 0.5 * (nodes + 1.0), 0.5 * weights
        momentum_gain = ca.SX.zeros(3)
        quad = ca.SX.zeros(3)
        for sigma, weight in zip(nodes, weights):
            t = sigma * h
            force = (1 - sigma) * force0 + sigma * force1
            torque = (1 - sigma) * torque0 + sigma * torque1
            com = com_at(t)
            momentum_rate = G0 * (torque + ca.cross(reference - com, force))
            acceleration = acceleration0 + jerk * t
            momentum_gain += weight * h * momentum_rate
            quad += weight * h * ca.vertcat(ca.sumsqr(acceleration), ca.sumsqr(momentum_rate), 0)
        if s.proxy_nodes == "midpoint":
            quad[2] = h * self.proxy_cost(com_at(h / 2), p_int)
        else:
            for sigma, weight in zip(nodes, weights):
                quad[2] += weight * h * self.proxy_cost(com_at(sigma * h), p_int)
        momentum1 = momentum0 + momentum_gain
        x_next = ca.vertcat(com_at(h), velocity0 + acceleration0 * h + jerk * h**2 / 2,
                            momentum1, wrench1)
        rate = ca.sumsqr(wrench1 - wrench0) / ca.fmax(h, 1e-6)  # integral of ||d omega/dt||^2
        if self.durations:
            x_next = ca.vertcat(x_next, scale + switch * scale_jump)
            if self.keep_total:
                x_next = ca.vertcat(x_next, X[nx + 7] + h - h_nominal)
            # a jump off a switch does not act: regularised to 0 (zero at the optimum)
            rate += (1 - switch) * scale_jump**2
        effort = h * ca.sumsqr(U[:nf])  # rectangle rule; it only selects one force distribution
        momentum = h * (ca.sumsqr(momentum0) + ca.sumsqr(momentum1)) / 2  # trapezoid of ||L/m||^2
        terms = ca.vertcat(s.weight_com_acceleration * quad[0], s.weight_angular_momentum_rate * quad[1],
                           s.weight_proxy * quad[2], s.weight_force_regularization * effort,
                           s.weight_control_rate * rate, 0, s.weight_angular_momentum * momentum)
        self.cost_names = ("com_acceleration", "angular_momentum_rate", "kinematic_proxy",
                           "force_regularization", "control_rate", "terminal_rest", "angular_momentum")
        self.stage = ca.Function("stage", [X, U, p_int], [x_next, terms], ["X", "U", "p"], ["X_next", "terms"])
        # the proxy integral's CoM samples and their weights [s]; they are affine in (X, U)
        # without free durations, which the compiled Hessian exploits (.derivatives)
        samples = [(0.5, 1.0)] if s.proxy_nodes == "midpoint" else list(zip(nodes, weights))
        self.proxy_samples = ca.Function("proxy_samples", [X, U, p_int],
                                         [ca.horzcat(*[com_at(sigma * h) for sigma, _ in samples]),
                                          ca.vertcat(*[weight * h for _, weight in samples])])
        p_node = ca.SX.sym("p_node", self.node_parameter_size)
        forces = ca.SX.sym("f", nf)
        path = self._path_expression(X[9:15], forces, p_node)
        if self.momentum_limit is not None:
            # squared, so smooth at L = 0; scaled to 1 at the bound for the solver's tolerance
            limit = self.momentum_limit / self.robot.mass
            path = ca.vertcat(path, ca.sumsqr(X[6:9]) / limit**2)
        if self.durations:
            path = ca.vertcat(path, X[nx + 6])
        self.node_constraints = ca.Function("path", [X, forces, p_node], [path])

        # Rows in fatrop's stage order: [gap_0, path_0, gap_1, path_1, ..., path_N];
        # x(0) = x0 is part of path_0.
        variables, constraints, equality = [], [], []
        # compiled: an MX graph of stage calls, so the generated C holds one copy of each stage
        Sym = ca.MX if s.compiled else ca.SX
        total_terms = Sym.zeros(len(self.cost_names))
        P_int = Sym.sym("P_int", self.interval_parameter_size, N)
        P_node = Sym.sym("P_node", self.node_parameter_size, N + 1)
        x_init = Sym.sym("x_init", nx)
        node_mask = self._node_equality_mask()
        X_k = Sym.sym("X_0", self.stage_state_size)
        for k in range(N):
            U_k = Sym.sym(f"U_{k}", self.control_size)
            X_next, terms = self.stage(X_k, U_k, P_int[:, k])
            total_terms += terms
            X_k1 = Sym.sym(f"X_{k + 1}", self.stage_state_size)
            constraints.append(X_k1 - X_next)
            equality += [True] * self.stage_state_size
            if k == 0:
                constraints.append(X_k[:nx] - x_init)
                equality += [True] * nx
                if self.keep_total:
                    constraints.append(X_k[nx + 7])
                    equality.append(True)
            constraints.append(self.node_constraints(X_k, U_k[:nf], P_node[:, k]))
            equality += node_mask
            total_terms[5] += self.rest_penalty(X_k, P_node[:, k])
            variables += [X_k, U_k]
            X_k = X_k1
        U_N = Sym.sym("U_N", nf)
        variables += [X_k, U_N]
        constraints.append(self.node_constraints(X_k, U_N, P_node[:, N]))
        equality += node_mask
        if self.keep_total:
            constraints.append(X_k[nx + 7])
            equality.append(True)
        total_terms[5] += self.rest_penalty(X_k, P_node[:, N])
        h_last = P_int[0, N - 1]
        if self.durations:  # s_N = s_{N-1}: no switch at the last node
            h_last = self.step_length(h_last, X_k[nx + 6], P_int[-2, N - 1])
        total_terms[3] += s.weight_force_regularization * h_last * ca.sumsqr(U_N)
        g = ca.vertcat(*constraints)
        w = ca.vertcat(*variables)
        p = ca.vertcat(x_init, ca.vec(P_int), ca.vec(P_node))

        self.variable_size, self.constraint_size, self.parameter_size = w.numel(), g.numel(), p.numel()
        self._terms = ca.Function("terms", [w, p], [total_terms])
        self._equality = equality
        self._index_layout()
        self._symbolic_nlp = {"x": w, "p": p, "f": ca.sum1(total_terms), "g": g}
        self._nlps: dict[str, dict | str] = {}
        self.solver = self._nlpsol("centroidal_ocp", s.solver, s.initial_barrier)
        self.terms_function = ca.external("terms", self._nlps[s.solver]) if s.compiled else self._terms
        self._warm_solver: ca.Function | None = None
        self._cold_solvers: dict[str, ca.Function] = {s.solver: self.solver}

    def _nlpsol(self, name: str, plugin: str, barrier_init: float, warm: bool = False) -> ca.Function:
        """An nlpsol of the problem for ``plugin``; compiled, on that plugin's
        library, built on first use (the Hessian's outputs differ between
        plugins: ipopt takes its upper triangle, fatrop the Lagrangian's
        gradient and the full Hessian)."""
        nlp = self._nlps.get(plugin)
        if nlp is None:
            nlp = self._symbolic_nlp
            if self.settings.compiled:
                template = ca.nlpsol("centroidal_ocp", plugin, nlp, self._solver_options(plugin, barrier_init))
                w, p, f, g = (nlp[key] for key in ("x", "p", "f", "g"))
                hessian = structured_hessian(self, w, p, f, g, template.get_function("nlp_hess_l"))
                jacobian = structured_jacobian(self, w, p, g, template.get_function("nlp_jac_g"))
                nlp = str(compiled_library(template, f"centroidal_ocp_{plugin}", [hessian, jacobian, self._terms]))
            self._nlps[plugin] = nlp
        return ca.nlpsol(name, plugin, nlp, self._solver_options(plugin, barrier_init, warm))

    @property
    def warm_solver(self) -> ca.Function:
        """The solver of warm-started solves (``OcpSettings.warm_solver_name``,
        its barrier ``warm_barrier``; built on first use: only receding
        horizon needs it)."""
        if self._warm_solver is None:
            self._warm_solver = self._nlpsol("centroidal_ocp_warm", self.settings.warm_solver_name,
                                             self.settings.warm_barrier, warm=True)
        return self._warm_solver

    def cold_solver(self, plugin: str) -> ca.Function:
        """The solver of cold solves on ``plugin`` (``fatrop`` or ``ipopt``;
        ``settings.solver``'s is ``solver``), another plugin at its default
        initial barrier (``initial_barrier`` without ``barrier_init``); built
        on first use, on the same problem (its cones and compiled functions):
        a fallback when the configured solver fails."""
        if plugin not in self._cold_solvers:
            barrier = replace(self.settings, solver=plugin, barrier_init=None).initial_barrier
            self._cold_solvers[plugin] = self._nlpsol(f"centroidal_ocp_{plugin}", plugin, barrier)
        return self._cold_solvers[plugin]

    def rest_penalty(self, X: ca.SX, p_node: ca.SX) -> ca.SX:
        """Eq. (20e) at rest from the end of the sequence on: a stiff penalty
        on (dc [m/s], L/m [m^2/s], ddc [m/s^2]) at the flagged nodes (equal
        bounds would leave an interior-point solver no interior) and, with
        ``rest_centred``, on the CoM's horizontal distance [m] to the node's
        rest position (``rest_centre``)."""
        acceleration = G0 * X[9:12] + ca.DM([0.0, 0.0, -G0])
        penalty = ca.sumsqr(X[3:9]) + ca.sumsqr(acceleration)
        if self.settings.rest_centred:
            penalty += ca.sumsqr(X[0:2] - p_node[-3:-1])
        return self.settings.weight_rest * p_node[-1] * penalty

    def proxy_cost(self, com: ca.SX, p_int: ca.SX) -> ca.SX:
        """Integrand of the proxy term, -log p(c | the interval's contacts)."""
        return -self._log_proxy(com, p_int)

    def _path_expression(self, wrench: ca.SX, forces: ca.SX, p_node: ca.SX) -> ca.SX:
        """Node constraints.

        forces: omega - A f = 0 and the smooth Lorentz cones
        mu f.n - sqrt(||f_t||^2 + eps^2) >= 0 (strictly inside the cone);
        wrench: the quadratic CWC of each adjacent phase as d.w >= 0 and
        (alpha d.w)^2 - ||M w||^2 >= 0, exactly ||M w|| <= alpha d.w. Both
        forms were chosen by measurement: the squared CWC converged on every
        receding-horizon window of the flat walk in 10-21 iterations where
        the smooth one failed on some; for point forces the smooth form was
        the robust one.
        """
        eps = self.settings.cone_smoothing
        rows = []
        if self.settings.control == "forces":
            wrench_of_forces = ca.SX.zeros(6)
            cones = []
            point = 0
            for index, slot in enumerate(self.slots):
                base = 3 * self.point_count + 5 * index
                normal, mu, active = p_node[base:base + 3], p_node[base + 3], p_node[base + 4]
                for j in range(len(slot.points_local)):
                    force = forces[slot.force_offset + 3 * j:slot.force_offset + 3 * j + 3]
                    lever = p_node[3 * point:3 * point + 3]
                    # an inactive contact's force is free, regularised to 0, and
                    # does not act: no equal bounds, which interior points dislike
                    wrench_of_forces += active * ca.vertcat(force, ca.cross(lever, force))
                    normal_force = ca.dot(normal, force)
                    tangential = force - normal_force * normal
                    cones.append(mu * normal_force - ca.sqrt(ca.sumsqr(tangential) + eps**2))
                    point += 1
            # the landing ramp's rows: the forces of a ramping contact, before its scale rho,
            # push at most the node's total force along its normal (bounds in the parameters)
            ramps = []
            for index, slot in enumerate(self.slots):
                normal = p_node[3 * self.point_count + 5 * index:3 * self.point_count + 5 * index + 3]
                pushed = sum((forces[slot.force_offset + 3 * j:slot.force_offset + 3 * j + 3]
                              for j in range(len(slot.points_local))), ca.SX.zeros(3))
                ramps.append(ca.dot(normal, pushed - wrench[0:3]))
            return ca.vertcat(wrench - wrench_of_forces, *cones, *ramps)
        if self.settings.wrench_cone == "linear":
            rows_per_slot = self.settings.linear_cone_rows
            for slot in range(2):
                facets = ca.reshape(p_node[6 * rows_per_slot * slot:6 * rows_per_slot * (slot + 1)], rows_per_slot, 6)
                rows.append(ca.mtimes(facets, wrench))
            return ca.vertcat(*rows)
        for slot in range(2):
            base = 42 * slot
            direction, shape = p_node[base:base + 6], ca.reshape(p_node[base + 6:base + 42], 6, 6)
            axial = ca.dot(direction, wrench)
            rows += [axial, axial**2 - ca.sumsqr(ca.mtimes(shape, wrench))]
        if self.null_row_count:
            rows.append(ca.mtimes(ca.reshape(p_node[84:120], 6, 6), wrench))
        return ca.vertcat(*rows)

    def _index_layout(self) -> None:
        nx, nf, N = STATE_SIZE, self.force_size, self.intervals
        stride = self.stage_state_size + self.control_size
        starts = np.arange(N + 1) * stride
        self.x_index = starts[:, None] + np.arange(nx)
        self.wrench_index = starts[:, None] + nx + np.arange(6)
        self.force_index = starts[:, None] + self.stage_state_size + np.arange(nf)
        self.next_wrench_index = starts[:N, None] + self.stage_state_size + nf + np.arange(6)
        # time scale s_k of each node (empty without free durations)
        self.scale_index = starts + nx + 6 if self.durations else np.zeros(0, dtype=int)
        nc, gap = self.node_constraint_size, self.stage_state_size
        path_rows, gap_rows, row = [], [], 0
        for k in range(N):
            gap_rows.append(np.arange(row, row + gap))
            row += gap + (nx + self.keep_total if k == 0 else 0)
            path_rows.append(np.arange(row, row + nc))
            row += nc
        path_rows.append(np.arange(row, row + nc))
        self.path_rows = np.array(path_rows)
        self.gap_rows = np.concatenate(gap_rows)
        self.stage_path_sizes = [nx + self.keep_total + nc] + [nc] * (N - 1) + [nc + self.keep_total]

    def _solver_options(self, plugin: str, barrier_init: float, warm: bool = False) -> dict:
        s = self.settings
        common = {"expand": not s.compiled, "print_time": False}
        if plugin == "ipopt":
            options = {"print_level": 0, "max_iter": s.max_iterations, "tol": s.tolerance,
                       "constr_viol_tol": s.tolerance, "mu_strategy": "monotone", "mu_init": barrier_init,
                       # AMD ordering: the LWC's ~1e5 facet rows factor in half the time
                       # of the default's (debris, 19 iterations: 5.0 s vs 9.3 s), others alike
                       "mumps_pivot_order": 0, "sb": "yes"}
            if warm:
                # start from the shifted primal and dual iterate as it is (shift_duals): pushing
                # it off its active bounds would undo the warm start
                options.update({"warm_start_init_point": "yes", **{f"warm_start_{name}": WARM_START_PUSH for name in (
                    "bound_push", "bound_frac", "slack_bound_push", "slack_bound_frac", "mult_bound_push")}})
            return {**common, "ipopt": options}
        return {**common, "structure_detection": "manual", "N": self.intervals,
                "nx": [self.stage_state_size] * (self.intervals + 1),
                "nu": [self.control_size] * self.intervals + [self.force_size],
                "ng": self.stage_path_sizes, "equality": self._equality, "debug": False,
                "fatrop": {"print_level": 0, "max_iter": s.max_iterations, "tol": s.tolerance,
                           "mu_init": barrier_init}}

    # ------------------------------------------------------------------ parameters
    def _phase_cone(self, phase: ContactPhase):
        """Quadratic CWC of a phase about its own mean contact point (cached)."""
        cached = self._cone_cache.get((phase,), b"quadratic")
        if cached is not _IdentityCache.MISSING:
            return cached
        from ..cwc import PAPER_ALPHA, ExactCwc, build_quadratic_cwc, tune_alpha

        points, normals, mus = self._phase_points(phase)
        tuned = self.settings.cwc_alpha == TUNED_ALPHA
        cone = build_quadratic_cwc(points, normals, mus, alpha=PAPER_ALPHA if tuned else self.settings.cwc_alpha,
                                   reference_point=self.reference_point(phase))
        if tuned:
            exact = ExactCwc.from_arrays(points, normals, mus, reference_point=self.reference_point(phase))
            cone = replace(cone, alpha=tune_alpha(cone, exact, newton=self.distribution_newton).alpha)
        return self._cone_cache.put((phase,), b"quadratic", cone)

    def _phase_points(self, phase: ContactPhase) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        points, normals, mus = [], [], []
        for slot in self.slots:
            patch = phase.contact(slot.name)
            if patch is None:
                continue
            for point_local in slot.points_local:
                points.append(patch.position_world + patch.rotation_world @ point_local)
                normals.append(patch.normal_world)
                mus.append(patch.friction_coefficient)
        return np.array(points), np.array(normals), self.settings.effective_friction(np.array(mus))

    @staticmethod
    def reference_point(phase: ContactPhase) -> np.ndarray:
        """Mean contact position of a phase [m]: its CWC is built about it."""
        return np.mean([c.position_world for c in phase.contacts], axis=0)

    def window_reference(self, sequence: ContactSequence, grid: ShootingGrid) -> np.ndarray:
        """Point the wrench torques are taken about over a whole window [m]:
        one point for every node, so a node's wrench means the same on both
        sides of a contact switch."""
        return self.reference_point(sequence.phases[grid.phase_of_interval[0]])

    def parameters(self, sequence: ContactSequence, grid: ShootingGrid, x0: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Parameter vector and bounds (lbx, ubx, lbg, ubg) of a window."""
        N = self.intervals
        P_int = np.zeros((self.interval_parameter_size, N))
        P_node = np.zeros((self.node_parameter_size, N + 1))
        lbx = np.full(self.variable_size, -INF)
        ubx = np.full(self.variable_size, INF)
        lbg = np.zeros(self.constraint_size)
        ubg = np.zeros(self.constraint_size)
        phases = [sequence.phases[i] for i in grid.phase_of_interval]
        reference = self.window_reference(sequence, grid)
        for k, phase in enumerate(phases):
            P_int[:, k] = self._interval_column(phase, reference)
        P_int[0] = grid.durations
        if self.durations:
            P_int[-2:] = self.scale_flags(sequence, grid)
        size = self.contact_constraint_size
        node_phases = grid.phase_of_node
        for k in range(N + 1):
            neighbours = tuple(phases[i] for i in (k - 1, k) if 0 <= i < N)
            if k == N and node_phases[N] != grid.phase_of_interval[N - 1]:
                # a window ending on a switch: its last node belongs to the phase that starts there too
                neighbours += (sequence.phases[node_phases[N]],)
            fractions = self.node_fractions(sequence, grid, k)
            if fractions and self.settings.control == "wrench":
                stance = self._stance_phase(sequence, int(node_phases[k]), fractions)
                if stance is not None:  # the stance alone must carry the wrench: see the module docstring
                    neighbours = (stance, sequence.phases[node_phases[k]])
            column, lower, upper = self._node_column(neighbours, reference)
            P_node[:, k] = column
            rows = self.path_rows[k]
            lbg[rows[:size]] = lower
            ubg[rows[:size]] = upper
            if fractions and self.settings.control == "forces":
                self._ramp_forces(k, fractions, rows, P_node, lbg, ubg)
            if self.momentum_rows:  # node 0 is x0's: a measured state may exceed the bound
                lbg[rows[size]], ubg[rows[size]] = -INF, 1.0 if k > 0 else INF
            if self.durations:
                lbg[rows[-1]], ubg[rows[-1]] = self.settings.duration_bounds
        P_node[-3:-1, grid.at_rest_from:] = rest_centre(sequence)[:, None]
        P_node[-1, grid.at_rest_from:] = 1.0
        p = np.concatenate([x0, P_int.reshape(-1, order="F"), P_node.reshape(-1, order="F")])
        return p, lbx, ubx, lbg, ubg

    def _interval_column(self, phase: ContactPhase, reference: np.ndarray) -> np.ndarray:
        """An interval's parameters but its duration: reference point, then per
        effector its activity, position and rotation (cached: a phase's
        intervals, in every window that shares its reference, have the same)."""
        key = reference.tobytes()
        cached = self._interval_columns.get((phase,), key)
        if cached is not _IdentityCache.MISSING:
            return cached
        column = np.zeros(self.interval_parameter_size)
        column[1:4] = reference
        for index, slot in enumerate(self.slots):
            patch = phase.contact(slot.name)
            base = 4 + 13 * index
            rotation = np.eye(3) if patch is None else np.asarray(patch.rotation_world)
            column[base + 4:base + 13] = rotation.reshape(-1, order="F")
            if patch is not None:
                column[base] = 1.0
                column[base + 1:base + 4] = patch.position_world
        return self._interval_columns.put((phase,), key, column)

    def _node_column(self, neighbours: tuple[ContactPhase, ...], reference: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """A node's parameters and the bounds of its contact rows, from the
        phases on either side of it (cached, like the intervals')."""
        key = reference.tobytes()
        cached = self._node_columns.get(neighbours, key)
        if cached is not _IdentityCache.MISSING:
            return cached
        column = np.zeros((self.node_parameter_size, 1))
        rows = np.arange(self.contact_constraint_size)
        lower, upper = np.zeros(len(rows)), np.zeros(len(rows))
        if self.settings.control == "forces":
            fill = self._force_node
        elif self.settings.wrench_cone == "linear":
            fill = self._linear_wrench_node
        else:
            fill = self._wrench_node
        fill(0, list(neighbours), reference, rows, column, lower, upper)
        return self._node_columns.put(neighbours, key, (column[:, 0], lower, upper))

    def pieces(self, sequence: ContactSequence, grid: ShootingGrid) -> np.ndarray:
        """Phase index of each interval, or -1 on the at-rest tail after the
        end of the sequence, shape (N,)."""
        mids = 0.5 * (grid.times[:-1] + grid.times[1:])
        return np.where(mids < sequence.duration, grid.phase_of_interval, -1)

    def scale_flags(self, sequence: ContactSequence, grid: ShootingGrid) -> np.ndarray:
        """Per interval (``scaled``, ``switch``), shape (2, N): it belongs to
        a phase (its duration scales), and its end is a switch between two
        phases (the time scale may jump there; into the tail it may not, so
        the tail's unused scale stays determined)."""
        pieces = self.pieces(sequence, grid)
        switch = np.zeros(len(pieces))
        switch[:-1] = (pieces[1:] != pieces[:-1]) & (pieces[1:] >= 0)
        return np.vstack([pieces >= 0, switch])

    def _force_node(self, k: int, neighbours: list[ContactPhase], reference: np.ndarray, rows: np.ndarray,
                    P_node: np.ndarray, lbg: np.ndarray, ubg: np.ndarray) -> None:
        """A point force acts at a node only if its contact is active on both
        sides of it; its cone is enforced there."""
        point = 0
        for index, slot in enumerate(self.slots):
            patches = [ph.contact(slot.name) for ph in neighbours]
            n_points = len(slot.points_local)
            cone_rows = rows[6 + point:6 + point + n_points]
            base = 3 * self.point_count + 5 * index
            if all(patch is not None for patch in patches):
                patch = patches[0]
                points = patch.position_world + slot.points_local @ np.asarray(patch.rotation_world).T
                P_node[3 * point:3 * (point + n_points), k] = (points - reference).reshape(-1)
                P_node[base:base + 3, k] = patch.normal_world
                P_node[base + 3, k] = self.settings.effective_friction(patch.friction_coefficient)
                P_node[base + 4, k] = 1.0
                ubg[cone_rows] = INF
            else:
                P_node[base + 2, k] = 1.0
                lbg[cone_rows], ubg[cone_rows] = -INF, INF
            point += n_points
        ramp_rows = rows[6 + self.point_count:]  # free unless the node ramps a landing in (_ramp_forces)
        lbg[ramp_rows], ubg[ramp_rows] = -INF, INF

    def _ramp_forces(self, k: int, fractions: dict[str, float], rows: np.ndarray, P_node: np.ndarray,
                     lbg: np.ndarray, ubg: np.ndarray) -> None:
        """Landing ramp of the point forces at node k: a ramping contact's
        forces act scaled by its fraction rho, its ramp row bounds them by the
        node's total force along its normal; at rho = 0 it is inactive."""
        point = 0
        for index, slot in enumerate(self.slots):
            n_points = len(slot.points_local)
            base = 3 * self.point_count + 5 * index
            rho = fractions.get(slot.name)
            if rho is not None and P_node[base + 4, k] > 0.0:
                if rho > 0.0:
                    P_node[base + 4, k] = rho
                    ubg[rows[6 + self.point_count + index]] = 0.0
                else:
                    P_node[base:base + 5, k] = [0.0, 0.0, 1.0, 0.0, 0.0]
                    cone_rows = rows[6 + point:6 + point + n_points]
                    lbg[cone_rows], ubg[cone_rows] = -INF, INF
            point += n_points

    def node_fractions(self, sequence: ContactSequence, grid: ShootingGrid, k: int) -> dict[str, float]:
        """Effectors of node k's phase ramping in at its time, and their
        fraction rho of the load [-] (``OcpSettings.landing_ramp_s``)."""
        return sequence.landing_fractions(int(grid.phase_of_node[k]), float(grid.times[k]),
                                          self.settings.landing_ramp_s)

    def _stance_phase(self, sequence: ContactSequence, index: int, ramping: Iterable[str]) -> ContactPhase | None:
        """Phase ``index`` without the ``ramping`` effectors, or None when no
        contact is left: the previous phase itself when it holds exactly these
        contacts (a plain landing: its cones exist), else a phase of its own,
        cached so that its cones are built once."""
        phase = sequence.phases[index]
        previous = sequence.phases[index - 1] if index > 0 else phase
        names = sorted(ramping)
        key = ",".join(names).encode()
        cached = self._stance_cache.get((phase, previous), key)
        if cached is not _IdentityCache.MISSING:
            return cached
        contacts = tuple(c for c in phase.contacts if c.effector not in names)
        if not contacts:
            stance = None
        elif _same_contacts(previous.contacts, contacts):
            stance = previous
        else:
            stance = ContactPhase(phase.duration, contacts)
        return self._stance_cache.put((phase, previous), key, stance)

    def node_blend(self, sequence: ContactSequence, grid: ShootingGrid, k: int) -> list[tuple[ContactPhase, float]]:
        """The contact sets node k's wrench is distributed over and their
        weights (summing to 1): its phase alone, or during a landing ramp the
        nested stances, the one without any ramping contact weighted 1 -
        rho_max, ..., the whole phase rho_min; each ramping contact thereby
        carries its own rho times its share."""
        index = int(grid.phase_of_node[k])
        phase = sequence.phases[index]
        fractions = self.node_fractions(sequence, grid, k)
        if not fractions or self._stance_phase(sequence, index, fractions) is None:
            return [(phase, 1.0)]
        order = sorted(fractions, key=fractions.get, reverse=True)
        rhos = [1.0] + [fractions[name] for name in order] + [0.0]
        blend = []
        for j in range(len(order) + 1):
            weight = rhos[j] - rhos[j + 1]
            if weight > 0.0:
                blend.append((self._stance_phase(sequence, index, order[j:]) if j < len(order) else phase, weight))
        return blend

    def _wrench_node(self, k: int, neighbours: list[ContactPhase], reference: np.ndarray, rows: np.ndarray,
                     P_node: np.ndarray, lbg: np.ndarray, ubg: np.ndarray) -> None:
        """The node wrench must lie in the CWC of every phase it borders."""
        null_space: list[np.ndarray] = []
        for slot_index in range(2):
            phase = neighbours[min(slot_index, len(neighbours) - 1)]
            cone = self._phase_cone(phase)
            P_node[42 * slot_index:42 * slot_index + 42, k] = self._cone_node_parameters(cone, reference)
            ubg[rows[2 * slot_index:2 * slot_index + 2]] = INF
            null_space.append(self._null_rows(cone))
        nulls = np.vstack(null_space)
        if len(nulls) and not self.null_row_count:
            raise PlanError("degenerate_cwc", "the wrench formulation needs a 6D centroidal wrench cone; "
                            "this phase's contacts span less (use control=forces)", phase=None)
        if self.null_row_count:
            _, singular, vt = np.linalg.svd(nulls if len(nulls) else np.zeros((1, 6)))
            basis = vt[:int(np.sum(singular > 1e-9))]
            null_matrix = np.zeros((6, 6))
            null_matrix[:len(basis)] = basis
            P_node[84:120, k] = null_matrix.reshape(-1, order="F")
            free = rows[4 + len(basis):]
            lbg[free], ubg[free] = -INF, INF

    def _linear_wrench_node(self, k: int, neighbours: list[ContactPhase], reference: np.ndarray,
                            rows: np.ndarray, P_node: np.ndarray, lbg: np.ndarray, ubg: np.ndarray) -> None:
        """LWC (paper Table II): H w <= 0 for the double-description facets of
        every phase the node borders; unused rows are free (a node inside a
        phase leaves its second slot free: the same facets twice would double
        the interior point's work for nothing)."""
        rows_per_slot = self.settings.linear_cone_rows
        bordered = neighbours[:1] if neighbours[-1] is neighbours[0] else neighbours
        for slot_index in range(2):
            slot_rows = rows[rows_per_slot * slot_index:rows_per_slot * (slot_index + 1)]
            lbg[slot_rows] = -INF
            if slot_index >= len(bordered):
                ubg[slot_rows] = INF
                continue
            cone = self._phase_linear_cone(bordered[slot_index])
            facets = cone.inequalities @ _wrench_transfer(reference - cone.reference_point)
            if len(facets) > rows_per_slot:
                raise PlanError("lwc_too_large", f"the linear CWC has {len(facets)} facets, more than the "
                                f"{rows_per_slot} rows the OCP was built with (linear_cone_rows)")
            block = np.zeros((rows_per_slot, 6))
            block[:len(facets)] = facets
            start = 6 * rows_per_slot * slot_index
            P_node[start:start + 6 * rows_per_slot, k] = block.reshape(-1, order="F")
            ubg[slot_rows[len(facets):]] = INF

    def _phase_linear_cone(self, phase: ContactPhase):
        """Linear CWC of a phase by double description (cached)."""
        cached = self._cone_cache.get((phase,), b"linear")
        if cached is not _IdentityCache.MISSING:
            return cached
        from ..cwc import linear_cwc

        points, normals, mus = self._phase_points(phase)
        return self._cone_cache.put((phase,), b"linear",
                                    linear_cwc(points, normals, mus, reference_point=self.reference_point(phase)))

    def _cone_node_parameters(self, cone, node_reference: np.ndarray) -> np.ndarray:
        """(D, M) of ``alpha D.w - ||M w|| >= 0`` for the wrench about ``node_reference``.

        The cone was built about its phase's reference point r_c; a wrench
        about r_n has torque tau_c = tau_n + (r_n - r_c) x f, a linear map T.
        Cached: a window's reference is its first phase's, the same for many ticks.
        """
        key = node_reference.tobytes()
        cached = self._node_parameter_cache.get((cone,), key)
        if cached is not _IdentityCache.MISSING:
            return cached
        B6, d6, Q6 = cone.padded()
        transfer = _wrench_transfer(node_reference - cone.reference_point)
        direction = cone.alpha * (transfer.T @ B6 @ d6)
        shape = Q6 @ B6.T @ transfer
        return self._node_parameter_cache.put((cone,), key, np.concatenate([direction, shape.reshape(-1, order="F")]))

    @staticmethod
    def _null_rows(cone) -> np.ndarray:
        basis = cone.basis
        if basis.shape[1] >= 6:
            return np.zeros((0, 6))
        return np.linalg.svd(np.eye(6) - basis @ basis.T)[0][:, :6 - basis.shape[1]].T

    # ------------------------------------------------------------------ solve
    def initial_guess(self, sequence: ContactSequence, grid: ShootingGrid, x0: np.ndarray) -> np.ndarray:
        """Paper Sec. V-C: CoM interpolated between the standing positions,
        at rest on every node, forces compensating gravity."""
        height = float(x0[2] - standing_com(sequence.phases[grid.phase_of_node[0]], 0.0)[2])
        guess = np.zeros(self.variable_size)
        end = standing_com(sequence.phases[-1], height)
        reference = self.window_reference(sequence, grid)
        span = max(sequence.duration - grid.times[0], 1e-9)
        phases = [sequence.phases[i] for i in grid.phase_of_interval]
        for k, t in enumerate(grid.times):
            ratio = float(np.clip((t - grid.times[0]) / span, 0.0, 1.0))
            com = (1 - ratio) * x0[:3] + ratio * end
            guess[self.x_index[k][:3]] = com
            guess[self.wrench_index[k]] = np.concatenate([[0.0, 0.0, 1.0], np.cross(com - reference, [0.0, 0.0, 1.0])])
            if self.force_size:
                neighbours = [phases[i] for i in (k - 1, k) if 0 <= i < self.intervals]
                active = [slot for slot in self.slots if all(ph.contact(slot.name) for ph in neighbours)]
                count = sum(len(slot.points_local) for slot in active)
                for slot in active:
                    for j in range(len(slot.points_local)):
                        guess[self.force_index[k][slot.force_offset + 3 * j + 2]] = 1.0 / count
        guess[self.next_wrench_index] = guess[self.wrench_index[1:]]
        guess[self.scale_index] = 1.0
        return guess

    def solve(self, sequence: ContactSequence, x0: np.ndarray | None = None, t0: float = 0.0,
              horizon: float | None = None, warm_start: OcpSolution | None = None,
              grid: ShootingGrid | None = None, plugin: str | None = None) -> OcpSolution:
        """Solve over [t0, t0 + horizon] (default: the whole sequence + 0.2 s at rest).

        Args:
            sequence: Validated contact sequence.
            x0: Centroidal state at t0 (c [m], dc [m/s], L/m [m^2/s]); default
                at rest above the first contacts.
            t0: Window start, from the sequence start [s].
            horizon: Window length [s].
            warm_start: Previous solution, shifted onto the new grid.
            grid: A ready grid (overrides t0 / horizon).
            plugin: NLP solver of a cold solve (``cold_solver``; default
                ``settings.solver``).
        """
        timings = {}
        start = time.perf_counter()
        if x0 is None:
            x0 = initial_state(sequence, self.robot)
        x0 = np.asarray(x0, dtype=float)
        if not np.all(np.isfinite(x0)):
            raise PlanError("non_finite", f"initial state is not finite: {x0.tolist()}")
        missing = [name for name in sequence.effectors if name not in self.slot_names]
        if missing:
            raise PlanError("unknown_effector", f"effectors {missing} are in contact, but this OCP was built "
                            f"for {list(self.slot_names)} only")
        if grid is None:
            horizon = sequence.duration + 0.2 - t0 if horizon is None else horizon
            grid = build_grid(sequence, t0, horizon, self.intervals)
        p, lbx, ubx, lbg, ubg = self.parameters(sequence, grid, x0)
        reference = self.window_reference(sequence, grid)
        if warm_start is not None:
            guess = self.shift(warm_start, grid, reference)
            lam = warm_start.dual_g if grid is warm_start.grid else None
            if lam is None and self.settings.warm_solver_name == "ipopt":  # fatrop ignores them
                lam = self.shift_duals(warm_start, grid)
        else:
            guess = self.initial_guess(sequence, grid, x0)
            lam = None
        guess[self.x_index[0]] = x0
        timings["parameters_s"] = time.perf_counter() - start
        args = dict(x0=guess, p=p, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        if lam is not None:
            args["lam_g0"] = lam
        solver = self.warm_solver if warm_start is not None else self.cold_solver(plugin or self.settings.solver)
        solve_start = time.perf_counter()
        result = solver(**args)
        timings["solver_s"] = time.perf_counter() - solve_start
        stats = solver.stats()
        primal = np.asarray(result["x"]).ravel()
        g = np.asarray(result["g"]).ravel()
        max_gap = float(np.max(np.abs(g[self.gap_rows]))) if len(self.gap_rows) else 0.0
        terms_function, names = self.terms_function, self.cost_names

        def term_values() -> dict[str, float]:
            return dict(zip(names, np.asarray(terms_function(primal, p)).ravel().tolist()))
        output_start = time.perf_counter()
        # on the grid and sequence the parameters were set from: a node's
        # landing fractions, hence its force blend (wrench) or activities
        # (forces), are the ones its constraints enforced
        trajectory = self.trajectory(sequence, grid, primal)
        timings["trajectory_s"] = time.perf_counter() - output_start
        solved_sequence = sequence
        if self.durations:
            grid, solved_sequence = self.retime(sequence, grid, primal)
            trajectory = replace(trajectory, times=grid.times.copy())
        nodes = np.hstack([primal[self.wrench_index], primal[self.force_index]])
        status = str(stats.get("return_status", "unknown"))
        converged = bool(stats.get("success", False)) and trajectory.is_finite()
        timings["total_s"] = time.perf_counter() - start
        return OcpSolution(trajectory, converged, status, int(stats.get("iter_count", -1)),
                           timings["total_s"], float(result["f"]), term_values,
                           max_gap, grid, primal, np.asarray(result["lam_g"]).ravel(), nodes, reference,
                           timings, solved_sequence)

    def retime(self, sequence: ContactSequence, grid: ShootingGrid, primal: np.ndarray
               ) -> tuple[ShootingGrid, ContactSequence]:
        """The grid and the sequence of a solution with optimised durations.

        Returns:
            The grid with node times [s] the cumulative sums of the scaled
            interval durations from ``grid.times[0]`` (same phases and rest
            index), and ``sequence`` with each phase lengthened by what its
            intervals in the window gained.
        """
        scaled, _ = self.scale_flags(sequence, grid)
        steps = self.step_length(grid.durations, primal[self.scale_index[:-1]], scaled)
        times = grid.times[0] + np.concatenate([[0.0], np.cumsum(steps)])
        gain = np.zeros(len(sequence.phases))
        np.add.at(gain, grid.phase_of_interval, (steps - grid.durations) * scaled)
        phases = tuple(replace(phase, duration=phase.duration + float(extra))
                       for phase, extra in zip(sequence.phases, gain))
        return replace(grid, times=times), replace(sequence, phases=phases)

    def shift(self, previous: OcpSolution, grid: ShootingGrid, reference: np.ndarray) -> np.ndarray:
        """Previous solution interpolated on a new grid (held after its end);
        node torques are moved to the new window's reference point."""
        old = np.hstack([previous.primal[self.x_index], previous.primal[self.wrench_index],
                         previous.primal[self.force_index]])
        offset = previous.wrench_reference - reference
        old[:, STATE_SIZE + 3:STATE_SIZE + 6] += np.cross(offset, old[:, STATE_SIZE:STATE_SIZE + 3])
        new = _interpolate_rows(previous.grid.times, old, grid.times)
        guess = np.zeros(self.variable_size)
        guess[self.x_index] = new[:, :STATE_SIZE]
        guess[self.wrench_index] = new[:, STATE_SIZE:STATE_SIZE + 6]
        guess[self.force_index] = new[:, STATE_SIZE + 6:]
        guess[self.next_wrench_index] = guess[self.wrench_index[1:]]
        guess[self.scale_index] = 1.0
        return guess

    def shift_duals(self, previous: OcpSolution, grid: ShootingGrid) -> np.ndarray:
        """Constraint multipliers of a previous solution interpolated on a new
        grid like :meth:`shift`, node by node (each node's path rows and the
        gap rows of its interval); the rows of x(0) = x0 keep theirs. ipopt
        starts from them (``warm_start_init_point``); fatrop 1.1.8 ignores
        them (it re-initialises its multipliers)."""
        rows = self._node_dual_rows
        old = np.zeros(rows.shape)
        valid = rows >= 0
        old[valid] = previous.dual_g[rows[valid]]
        new = _interpolate_rows(previous.grid.times, old, grid.times)
        duals = previous.dual_g.copy()
        duals[rows[valid]] = new[valid]
        return duals

    @cached_property
    def _node_dual_rows(self) -> np.ndarray:
        """Per node, its path rows then its interval's gap rows, padded with
        -1 (the last node has no interval), shape (N+1, width)."""
        gap = self.stage_state_size
        blocks = [np.concatenate([self.path_rows[k], self.gap_rows[k * gap:(k + 1) * gap]])
                  for k in range(self.intervals)] + [self.path_rows[self.intervals]]
        rows = np.full((len(blocks), max(len(b) for b in blocks)), -1, dtype=int)
        for k, block in enumerate(blocks):
            rows[k, :len(block)] = block
        return rows

    def trajectory(self, sequence: ContactSequence, grid: ShootingGrid, primal: np.ndarray
                   ) -> CentroidalTrajectory:
        """Physical (SI) trajectory on the nodes of a solution."""
        mass = self.robot.mass
        weight = mass * G0
        x, wrench = primal[self.x_index], primal[self.wrench_index]
        reference = self.window_reference(sequence, grid)
        accelerations = G0 * wrench[:, 0:3] + np.array([0.0, 0.0, -G0])
        momentum_rates = G0 * (wrench[:, 3:6] + np.cross(reference - x[:, 0:3], wrench[:, 0:3]))
        if self.settings.control == "forces":
            nodal = primal[self.force_index]
            forces = {slot.name: nodal[:, slot.force_offset:slot.force_offset + 3 * len(slot.points_local)]
                      .reshape(len(grid.times), -1, 3) * weight for slot in self.slots}
            activity = self.force_activity(sequence, grid)
            for index, slot in enumerate(self.slots):
                forces[slot.name] *= activity[:, index, None, None]
        else:
            forces = self.distribute_wrenches(sequence, grid, wrench, reference)
        return CentroidalTrajectory(grid.times.copy(), x[:, :3].copy(), x[:, 3:6].copy(), accelerations,
                                    x[:, 6:9] * mass, momentum_rates * mass, forces, mass, sequence.plan_id,
                                    grid.phase_of_node)

    def node_contact_points(self, sequence: ContactSequence, grid: ShootingGrid, k: int
                            ) -> dict[str, np.ndarray]:
        """World contact points [m] of the effectors of node k's phase (the
        contacts a knot has; one that lifts off at the node is not one of them,
        one that lands there is, with a force that ramps in from 0)."""
        return self._contact_points((sequence.phases[grid.phase_of_node[k]],))

    def force_activity(self, sequence: ContactSequence, grid: ShootingGrid) -> np.ndarray:
        """Scale of each effector's point forces in the node wrench (forces
        control), shape (N+1, effectors): 1 in contact on both sides of the
        node, else 0, and a landing contact's rho during its ramp (0 at its
        touch-down): what the node parameters say (``_force_node``,
        ``_ramp_forces``), what the trajectory reports."""
        activity = np.zeros((len(grid.times), len(self.slots)))
        for k in range(len(grid.times)):
            neighbours = [sequence.phases[grid.phase_of_interval[i]] for i in (k - 1, k) if 0 <= i < self.intervals]
            fractions = self.node_fractions(sequence, grid, k)
            for index, slot in enumerate(self.slots):
                if all(phase.contact(slot.name) is not None for phase in neighbours):
                    activity[k, index] = fractions.get(slot.name, 1.0)
        return activity

    def _contact_points(self, phases: tuple[ContactPhase, ...]) -> dict[str, np.ndarray]:
        """World contact points [m] of the effectors in contact in every one of ``phases``."""
        points = {}
        for slot in self.slots:
            patches = [ph.contact(slot.name) for ph in phases]
            if all(p is not None for p in patches):
                patch = patches[0]
                points[slot.name] = patch.position_world + slot.points_local @ np.asarray(patch.rotation_world).T
        return points

    def prepare(self, sequence: ContactSequence) -> None:
        """Build what the windows of ``sequence`` will need per phase (its CWC,
        and the exact cones of the force distribution, within phases and
        across switches), so that a receding-horizon tick does not pay
        1-3 ms when a phase enters its window.

        A phase whose cones cannot be built is skipped: the solve whose window
        first holds it reports why, as without this preparation.
        """
        if self.settings.control != "wrench":
            return
        phases = sequence.phases
        build_cone = self._phase_linear_cone if self.settings.wrench_cone == "linear" else self._phase_cone
        for phase in phases:
            try:
                build_cone(phase)
            except (ValueError, PlanError):
                continue
        for group in [(phase,) for phase in phases] + list(zip(phases[:-1], phases[1:])):
            try:
                contacts = self._phases_contacts(group)
            except (ValueError, PlanError):
                continue
            if contacts is not None:
                contacts.cone.prepare_distribution()

    @cached_property
    def distribution_newton(self) -> PaddedNewton | None:
        """The compiled dual Newton solve of the nodes' force distributions
        (:mod:`..cwc.dual_newton`), for up to every contact point of the robot;
        None when the OCP is interpreted (each node whose least-norm forces
        leave a cone then gets an SOCP: ~0.1 ms each, all 21 nodes of a
        horizon at rest near an edge of the support)."""
        if not self.settings.compiled or self.settings.control != "wrench":
            return None
        from ..cwc.dual_newton import PaddedNewton, newton_distribution_function

        return PaddedNewton(NativeFunction(newton_distribution_function(self.point_count)), self.point_count)

    def distribute_wrenches(self, sequence: ContactSequence, grid: ShootingGrid, wrench: np.ndarray,
                            reference: np.ndarray) -> dict[str, np.ndarray]:
        """Point forces [N] reproducing each node's wrench in the exact cones
        (the minimum-norm ones); NaN where no distribution exists."""
        weight = self.robot.mass * G0
        forces = {slot.name: np.zeros((len(grid.times), len(slot.points_local), 3)) for slot in self.slots}
        groups: dict[tuple, tuple[_NodeContacts, list[int], list[float]]] = {}
        for k in range(len(grid.times)):
            for phase, share in self.node_blend(sequence, grid, k):
                contacts = self._phases_contacts((phase,))
                if contacts is not None:
                    key = (id(contacts.cone), contacts.point_counts)
                    group = groups.setdefault(key, (contacts, [], []))
                    group[1].append(k)
                    group[2].append(share)
        # the nodes that share a contact set are distributed together
        for contacts, nodes, shares in groups.values():
            transfer = _wrench_transfer(reference - contacts.cone.contacts.reference_point)
            node_forces = contacts.cone.distribute(wrench[nodes] @ transfer.T * weight,
                                                   newton=self.distribution_newton)
            node_forces = node_forces * np.asarray(shares)[:, None, None]
            cursor = 0
            for name, count in contacts.point_counts:
                forces[name][nodes] += node_forces[:, cursor:cursor + count]
                cursor += count
        return forces

    def _node_contacts(self, sequence: ContactSequence, grid: ShootingGrid, k: int) -> _NodeContacts | None:
        """The exact cone of the contacts of node k's phase (None: no contact)."""
        return self._phases_contacts((sequence.phases[grid.phase_of_node[k]],))

    def _phases_contacts(self, phases: tuple[ContactPhase, ...]) -> _NodeContacts | None:
        """The exact cone of the contacts in every one of ``phases`` (None: no contact), cached per
        tuple of phases: the nodes of a phase, and of successive windows, share it."""
        cached = self._node_contacts_cache.get(phases)
        if cached is not _IdentityCache.MISSING:
            return cached
        from ..cwc import ExactCwc

        points = self._contact_points(phases)
        contacts = None
        if points:
            # where an effector is in contact on both sides, it is at the same place
            patches = {name: phases[-1].contact(name) or phases[0].contact(name) for name in points}
            stacked = np.vstack(list(points.values()))
            normals = np.vstack([np.tile(patches[name].normal_world, (len(pts), 1)) for name, pts in points.items()])
            mus = self.settings.effective_friction(np.concatenate(
                [np.full(len(pts), patches[name].friction_coefficient) for name, pts in points.items()]))
            # about the points' centroid, not the window's reference: one cone for every window
            cone_key = stacked.tobytes() + normals.tobytes() + mus.tobytes()
            if cone_key not in self._exact_cones:
                if len(self._exact_cones) > 1024:
                    self._exact_cones.clear()
                self._exact_cones[cone_key] = ExactCwc.from_arrays(stacked, normals, mus,
                                                                   reference_point=stacked.mean(axis=0))
            contacts = _NodeContacts(self._exact_cones[cone_key],
                                     tuple((name, len(pts)) for name, pts in points.items()))
        return self._node_contacts_cache.put(phases, b"", contacts)


class _IdentityCache:
    """Values keyed by objects' identities (and optional bytes). An id can be
    reused once its object is gone, so an entry keeps its objects and a hit
    must be the same objects. Cleared when it would hold more than
    ``capacity`` entries (None: never)."""

    MISSING = object()

    def __init__(self, capacity: int | None = 4096) -> None:
        self.capacity = capacity
        self._entries: dict[tuple, tuple[tuple, object]] = {}

    def get(self, objects: tuple, extra: bytes = b"") -> object:
        """The value stored for ``objects`` and ``extra``, or ``MISSING``."""
        entry = self._entries.get((tuple(map(id, objects)), extra))
        if entry is not None and all(a is b for a, b in zip(entry[0], objects)):
            return entry[1]
        return self.MISSING

    def put(self, objects: tuple, extra: bytes, value: object) -> object:
        """Store and return ``value``."""
        if self.capacity is not None and len(self._entries) >= self.capacity:
            self._entries.clear()
        self._entries[(tuple(map(id, objects)), extra)] = (objects, value)
        return value


@dataclass(frozen=True)
class _NodeContacts:
    """The contacts that may push at a node: their exact cone and, in its point order,
    each effector's number of points."""

    cone: ExactCwc
    point_counts: tuple[tuple[str, int], ...]


def _same_contacts(a: Sequence[ContactPatch], b: Sequence[ContactPatch]) -> bool:
    """The same effectors on the same placements, in the same order."""
    return len(a) == len(b) and all(
        p is q or (p.effector == q.effector and p.friction_coefficient == q.friction_coefficient
                   and np.array_equal(p.position_world, q.position_world)
                   and np.array_equal(p.rotation_world, q.rotation_world)) for p, q in zip(a, b))


def _interpolate_rows(times: np.ndarray, values: np.ndarray, new_times: np.ndarray) -> np.ndarray:
    """``np.interp`` of every column of ``values`` (one row per time, times
    increasing) at ``new_times``, held constant outside ``times``."""
    clipped = np.clip(new_times, times[0], times[-1])
    right = np.clip(np.searchsorted(times, clipped, side="right"), 1, len(times) - 1)
    left = right - 1
    span = times[right] - times[left]
    weight = np.divide(clipped - times[left], span, out=np.zeros_like(clipped), where=span > 0)
    return values[left] + weight[:, None] * (values[right] - values[left])


def _wrench_transfer(shift: np.ndarray) -> np.ndarray:
    """T with w_c = T w_n for torques about r_c = r_n - shift: tau_c = tau_n + shift x f."""
    transfer = np.eye(6)
    transfer[3:6, 0:3] = _skew(shift)
    return transfer


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
