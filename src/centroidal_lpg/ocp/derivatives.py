"""The OCP's derivatives for the compiled NLP, assembled from per-stage blocks.

CasADi differentiates the MX graph of N stage calls by sweeps of the whole
graph, one per colour of the derivative's sparsity (about 40 for the
Jacobian). The blocks below are SX functions of one stage, generated once and
mapped over the nodes: in receding horizon (20 intervals) the Hessian is
evaluated 8x faster.

Hessian of the Lagrangian.

Every stage couples only z_k = (X_k, U_k): the gap X_{k+1} - F(X_k, U_k) is
linear in X_{k+1}, the cost and the node constraints depend on z_k alone, so
the Hessian is block diagonal with one block per z_k (and a last one for
(X_N, U_N)).

The proxy -log p(c) takes 80 % of a block's instructions when it is
differentiated through the 21 stage variables (14 000 of 17 600 for the
wrench form). Its CoM samples are affine in z_k (``CentroidalOcp.
proxy_samples``; the interval duration is a parameter), so its block is
exactly ``sum_j w_j J_j^T H_c(c_j) J_j`` with the 3x3 Hessian H_c in the CoM
alone. With free durations the samples are not affine (h depends on z_k): the
proxy is then differentiated like the other terms.

Jacobian of the constraints: per stage, the gap's rows are
``[-dF/dz_k, I]`` on (z_k, X_{k+1}) and the node constraints' rows
``dpath/d(X_k, f_k)``; x(0) = x0 (and the time gained, with
``keep_total_duration``) add constant rows.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from ..dynamics import STATE_SIZE

if TYPE_CHECKING:
    from .problem import CentroidalOcp

OTHER_TERMS = (0, 1, 3, 4, 5, 6)
"""Indices of ``CentroidalOcp.cost_names`` other than the kinematic proxy (2)."""


def _stage_symbols(ocp: CentroidalOcp, control_size: int) -> tuple[ca.SX, ...]:
    """X, U, p_int, p_node, the cost multiplier sigma and the node constraints' multipliers."""
    return (ca.SX.sym("X", ocp.stage_state_size), ca.SX.sym("U", control_size),
            ca.SX.sym("p_int", ocp.interval_parameter_size), ca.SX.sym("p_node", ocp.node_parameter_size),
            ca.SX.sym("sigma"), ca.SX.sym("mu_path", ocp.node_constraint_size))


def stage_block_function(ocp: CentroidalOcp) -> ca.Function:
    """Hessian of a stage's Lagrangian in z_k = (X_k, U_k) (SX).

    Inputs: X, U, the interval and node parameters, the cost multiplier
    sigma, the gap multipliers and the node constraints' multipliers.
    """
    X, U, p_int, p_node, sigma, mu_path = _stage_symbols(ocp, ocp.control_size)
    lam_gap = ca.SX.sym("lam_gap", ocp.stage_state_size)
    z = ca.vertcat(X, U)
    x_next, terms = ocp.stage(X, U, p_int)
    chain_rule = ocp.proxy is not None and not ocp.durations
    cost_rows = list(OTHER_TERMS) if chain_rule else list(range(terms.numel()))
    # the gap is X_{k+1} - x_next: its multiplier enters with a minus sign
    lagrangian = (sigma * (ca.sum1(terms[cost_rows]) + ocp.rest_penalty(X, p_node))
                  - ca.dot(lam_gap, x_next) + ca.dot(mu_path, ocp.node_constraints(X, U[:ocp.force_size], p_node)))
    block = ca.hessian(lagrangian, z)[0]
    if chain_rule:
        block += sigma * ocp.settings.weight_proxy * _proxy_block(ocp, X, U, p_int, z)
    return ca.Function("stage_hessian", [X, U, p_int, p_node, sigma, lam_gap, mu_path], [block])


def _proxy_block(ocp: CentroidalOcp, X: ca.SX, U: ca.SX, p_int: ca.SX, z: ca.SX) -> ca.SX:
    """sum_j w_j J_j^T H_c(c_j) J_j: the proxy integral's Hessian in z, the samples c_j affine in z."""
    com = ca.SX.sym("c", 3)
    com_hessian = ca.Function("proxy_hessian", [com, p_int], [ca.hessian(ocp.proxy_cost(com, p_int), com)[0]])
    points, weights = ocp.proxy_samples(X, U, p_int)
    block = ca.SX(z.numel(), z.numel())
    for j in range(points.shape[1]):
        jacobian = ca.jacobian(points[:, j], z)
        block += weights[j] * ca.mtimes([jacobian.T, com_hessian(points[:, j], p_int), jacobian])
    return block


def last_block_function(ocp: CentroidalOcp) -> ca.Function:
    """Hessian of the last node's Lagrangian in (X_N, U_N) (SX): its rest
    penalty, the regularisation of U_N over the last interval and its node
    constraints."""
    X, U, p_int, p_node, sigma, mu_path = _stage_symbols(ocp, ocp.force_size)
    h_last = p_int[0]
    if ocp.durations:
        h_last = ocp.step_length(h_last, X[STATE_SIZE + 6], p_int[-2])
    cost = ocp.rest_penalty(X, p_node) + ocp.settings.weight_force_regularization * h_last * ca.sumsqr(U)
    lagrangian = sigma * cost + ca.dot(mu_path, ocp.node_constraints(X, U, p_node))
    block = ca.hessian(lagrangian, ca.vertcat(X, U))[0]
    return ca.Function("last_hessian", [X, U, p_int, p_node, sigma, mu_path], [block])


def structured_hessian(ocp: CentroidalOcp, w: ca.MX, p: ca.MX, f: ca.MX, g: ca.MX, template: ca.Function
                       ) -> ca.Function:
    """The NLP's ``nlp_hess_l`` from stage blocks, with ``template``'s signature.

    Args:
        ocp: The problem (its layout: ``x_index``, ``gap_rows``, ``path_rows``).
        w: Decision vector of the MX NLP.
        p: Its parameter vector.
        f: Its objective.
        g: Its constraints.
        template: The solver's own ``nlp_hess_l``: the outputs are the same
            (ipopt: the upper triangle; fatrop: the Lagrangian's gradient and
            the full Hessian).
    """
    N = ocp.intervals
    stride = ocp.stage_state_size + ocp.control_size
    lam_f = ca.MX.sym("lam_f")
    lam_g = ca.MX.sym("lam_g", g.numel())
    stages = ca.reshape(w[:N * stride], stride, N)
    states, controls = stages[:ocp.stage_state_size, :], stages[ocp.stage_state_size:, :]
    P_int, P_node = _parameter_blocks(ocp, p)
    gap_multipliers = ca.reshape(lam_g[ocp.gap_rows.tolist()], ocp.stage_state_size, N)
    path_multipliers = ca.reshape(lam_g[ocp.path_rows[:N].reshape(-1).tolist()], ocp.node_constraint_size, N)
    blocks = stage_block_function(ocp).map(N)(states, controls, P_int, P_node[:, :N], lam_f,
                                              gap_multipliers, path_multipliers)
    last = w[N * stride:]
    last_block = last_block_function(ocp)(last[:ocp.stage_state_size], last[ocp.stage_state_size:], P_int[:, N - 1],
                                          P_node[:, N], lam_f, lam_g[ocp.path_rows[N].tolist()])
    hessian = ca.diagcat(*ca.horzsplit(blocks, stride), last_block)
    outputs = []
    for index in range(template.n_out()):
        name = template.name_out(index)
        if name.startswith("grad"):
            outputs.append(ca.gradient(lam_f * f + ca.dot(lam_g, g), w))
        else:
            outputs.append(ca.triu(hessian) if name.startswith("triu") else hessian)
    return ca.Function(template.name(), [w, p, lam_f, lam_g], outputs,
                       [template.name_in(i) for i in range(template.n_in())],
                       [template.name_out(i) for i in range(template.n_out())])


def structured_jacobian(ocp: CentroidalOcp, w: ca.MX, p: ca.MX, g: ca.MX, template: ca.Function) -> ca.Function:
    """The NLP's ``nlp_jac_g`` from stage blocks, with ``template``'s signature
    (the constraints g and their Jacobian), rows in the order of g."""
    N, nX, nf = ocp.intervals, ocp.stage_state_size, ocp.force_size
    stride = nX + ocp.control_size
    width = w.numel()
    stages = ca.reshape(w[:N * stride], stride, N)
    last = w[N * stride:]
    P_int, P_node = _parameter_blocks(ocp, p)
    X, U = ca.SX.sym("X", nX), ca.SX.sym("U", ocp.control_size)
    p_int, p_node = ca.SX.sym("p_int", ocp.interval_parameter_size), ca.SX.sym("p_node", ocp.node_parameter_size)
    forces = ca.SX.sym("f", nf)
    dynamics = ca.Function("dynamics_jacobian", [X, U, p_int], [ca.jacobian(ocp.stage(X, U, p_int)[0], ca.vertcat(X, U))])
    path = ca.Function("path_jacobian", [X, forces, p_node],
                       [ca.jacobian(ocp.node_constraints(X, forces, p_node), ca.vertcat(X, forces))])
    dynamics_blocks = dynamics.map(N)(stages[:nX, :], stages[nX:, :], P_int)
    path_blocks = path.map(N + 1)(ca.horzcat(stages[:nX, :], last[:nX]), ca.horzcat(stages[nX:nX + nf, :], last[nX:]),
                                  P_node)
    # One sparse matrix from (row, column, value) triplets: padding every row block to the
    # full width instead made the generated C grow with N^2 (5 MB at N = 160).
    rows, columns = [], []

    def place(sparsity: ca.Sparsity, row_blocks: np.ndarray, first_column: int) -> None:
        """Triplets of one block per row of ``row_blocks`` (its rows of g), one stage apart."""
        block_rows, block_columns = (np.array(v, dtype=int) for v in sparsity.get_triplet())
        for k, block in enumerate(row_blocks):
            rows.append(block[block_rows])
            columns.append(first_column + k * stride + block_columns)

    gap_rows = ocp.gap_rows.reshape(N, nX)
    place(dynamics.sparsity_out(0), gap_rows, 0)  # -dF/dz_k on z_k
    place(ca.Sparsity.diag(nX), gap_rows, stride)  # I on X_{k+1}
    place(path.sparsity_out(0), ocp.path_rows, 0)  # on (X_k, f_k), the last one on (X_N, U_N)
    constant_rows = [nX + np.arange(STATE_SIZE)]  # x(0) = x0 follows gap_0
    constant_columns = [np.arange(STATE_SIZE)]
    if ocp.keep_total:  # tau_0 = 0 after x(0), tau_N = 0 last
        constant_rows += [np.array([nX + STATE_SIZE]), np.array([g.numel() - 1])]
        constant_columns += [np.array([STATE_SIZE + 7]), np.array([N * stride + STATE_SIZE + 7])]
    rows, columns = np.concatenate(rows + constant_rows), np.concatenate(columns + constant_columns)
    values = ca.vertcat(-dynamics_blocks.nz[:], ca.MX.ones(N * nX), path_blocks.nz[:],
                        ca.MX.ones(len(np.concatenate(constant_rows))))
    sparsity, mapping = ca.Sparsity.triplet(g.numel(), width, rows.tolist(), columns.tolist(), False)
    jacobian = ca.MX(sparsity, values[mapping])
    outputs = [g if template.name_out(i) == "g" else jacobian for i in range(template.n_out())]
    return ca.Function(template.name(), [w, p], outputs, [template.name_in(i) for i in range(template.n_in())],
                       [template.name_out(i) for i in range(template.n_out())])


def _parameter_blocks(ocp: CentroidalOcp, p: ca.MX) -> tuple[ca.MX, ca.MX]:
    """(P_int, P_node) of the parameter vector p = (x_init, vec(P_int), vec(P_node))."""
    N, size_int = ocp.intervals, ocp.interval_parameter_size
    P_int = ca.reshape(p[STATE_SIZE:STATE_SIZE + size_int * N], size_int, N)
    return P_int, ca.reshape(p[STATE_SIZE + size_int * N:], ocp.node_parameter_size, N + 1)
