"""The compiled OCP: its structured derivatives (``ocp.derivatives``), the
Hessian of the Lagrangian and the constraints' Jacobian, against CasADi's
automatic ones on seeded random points and multipliers; its per-term costs;
its force distribution (compiled dual Newton) against the SOCPs; and the
ctypes call of generated functions against CasADi's."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from centroidal_lpg.dynamics import G0
from centroidal_lpg.ocp import CentroidalOcp, OcpSettings
from centroidal_lpg.ocp.compiled import NativeFunction
from centroidal_lpg.ocp.problem import _wrench_transfer

INTERVALS = 8
HORIZON_S = 1.6

CASES = {
    "wrench, fatrop": dict(control="wrench"),
    "forces, fatrop": dict(control="forces"),
    "linear cone, ipopt": dict(control="wrench", wrench_cone="linear", linear_cone_rows=96, solver="ipopt"),
    "proxy on Gauss nodes": dict(control="wrench", proxy_nodes="gauss"),
    "||L/m||^2 and proxy weighted (the debris benchmark's)": dict(control="forces", weight_angular_momentum=10.0,
                                                                 weight_proxy=10.0),
    # free durations: the proxy's samples are not affine in (X, U), so no chain rule
    "free durations": dict(control="forces", duration_bounds=(0.8, 1.2), solver="ipopt"),
}


@pytest.fixture
def quick_compiles(tmp_path, monkeypatch):
    """Libraries in a fresh cache, built without optimisation (values are the same, builds 3x faster)."""
    import centroidal_lpg.ocp.compiled as compiled_module

    monkeypatch.setenv("LPG_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(compiled_module, "COMPILER_FLAGS", ("-O0", "-fPIC", "-shared"))


def _dense(values) -> list[np.ndarray]:
    values = values if isinstance(values, (list, tuple)) else [values]
    return [np.asarray(ca.densify(value)) for value in values]


@pytest.mark.parametrize("case", list(CASES))
def test_structured_derivatives_are_the_automatic_ones(case, robot, sequence, quick_compiles):
    compiled = CentroidalOcp(robot, OcpSettings(compiled=True, **CASES[case]), INTERVALS)
    automatic = CentroidalOcp(robot, OcpSettings(**CASES[case]), INTERVALS)
    solution = automatic.solve(sequence, horizon=HORIZON_S)
    p = automatic.parameters(sequence, solution.grid, solution.primal[automatic.x_index[0]])[0]
    rng = np.random.default_rng(7)
    for name in ("nlp_hess_l", "nlp_jac_g"):
        structured, reference = compiled.solver.get_function(name), automatic.solver.get_function(name)
        assert [structured.name_out(i) for i in range(structured.n_out())] == \
            [reference.name_out(i) for i in range(reference.n_out())]
        for _ in range(4):
            x = solution.primal + 0.05 * rng.normal(size=solution.primal.shape)
            arguments = [x, p] if name == "nlp_jac_g" else [x, p, rng.uniform(0.5, 2.0),
                                                            rng.normal(size=automatic.constraint_size)]
            for mine, theirs in zip(_dense(structured(*arguments)), _dense(reference(*arguments))):
                np.testing.assert_allclose(mine, theirs, rtol=1e-10, atol=1e-10 * max(np.abs(theirs).max(), 1.0))


@pytest.mark.slow  # a gcc build: 8 s of make test-quick at load 6 (2026-12-18)
def test_compiled_per_term_costs_are_the_interpreted_ones(robot, sequence, quick_compiles):
    compiled = CentroidalOcp(robot, OcpSettings(control="wrench", compiled=True), INTERVALS)
    automatic = CentroidalOcp(robot, OcpSettings(control="wrench"), INTERVALS)
    mine, theirs = compiled.solve(sequence, horizon=HORIZON_S), automatic.solve(sequence, horizon=HORIZON_S)
    assert mine.iterations == theirs.iterations
    for name, value in theirs.cost_terms.items():
        assert mine.cost_terms[name] == pytest.approx(value, rel=1e-9, abs=1e-12)


@pytest.mark.slow  # a gcc build: 8 s of make test-quick at load 6 (2026-12-18)
def test_compiled_distribution_is_the_socp_one(robot, sequence, quick_compiles):
    """The compiled wrench OCP distributes its node wrenches by dual Newton:
    the forces are the SOCPs' (to Clarabel's accuracy), in the cones, and
    reproduce each wrench."""
    compiled = CentroidalOcp(robot, OcpSettings(control="wrench", compiled=True), 2 * INTERVALS)
    solution = compiled.solve(sequence, horizon=2 * HORIZON_S)
    assert compiled.distribution_newton is not None
    wrench = solution.primal[compiled.wrench_index]
    compiled.__dict__["distribution_newton"] = None  # the SOCP path, on the same wrenches
    reference = compiled.distribute_wrenches(sequence, solution.grid, wrench, solution.wrench_reference)
    weight = robot.mass * G0
    solved_by_newton = 0
    for name, forces in solution.trajectory.contact_forces.items():
        assert np.isfinite(forces).all()
        np.testing.assert_allclose(forces, reference[name], atol=1e-5 * weight)
    for k in range(len(solution.grid.times)):
        contacts = compiled._node_contacts(sequence, solution.grid, k)
        if contacts is None:
            continue
        stacked = np.vstack([solution.trajectory.contact_forces[name][k] for name, _ in contacts.point_counts])
        assert contacts.cone._cone_violation(stacked.ravel()) <= 1e-12 * weight
        transfer = _wrench_transfer(solution.wrench_reference - contacts.cone.contacts.reference_point)
        target = transfer @ wrench[k] * weight
        np.testing.assert_allclose(contacts.cone.wrench_map @ stacked.ravel(), target, atol=1e-9 * weight)
        solved_by_newton += contacts.cone._cone_violation(contacts.cone._least_norm @ target) > 1e-7 * weight
    assert solved_by_newton >= 3  # nodes whose least-norm forces leave a cone


def test_native_call_is_casadis(quick_compiles):
    """Column-major matrices of uneven shapes, a scalar and a vector in, the
    same values out as CasADi's own call."""
    matrix, vector, scalar = ca.SX.sym("matrix", 2, 3), ca.SX.sym("vector", 3), ca.SX.sym("scalar")
    function = ca.Function("native_check", [matrix, vector, scalar],
                           [matrix @ vector * scalar, ca.sin(matrix).T, ca.sumsqr(vector) + scalar])
    native = NativeFunction(function)
    rng = np.random.default_rng(7)
    for _ in range(5):
        arguments = [rng.normal(size=(2, 3)), rng.normal(size=3), float(rng.normal())]
        for mine, theirs in zip(native(*arguments), function(*arguments)):
            np.testing.assert_allclose(mine, np.asarray(theirs), rtol=1e-15, atol=1e-15)
    with pytest.raises(ValueError, match="dense"):
        NativeFunction(ca.Function("sparse_out", [vector], [ca.SX(ca.Sparsity.diag(3))]))
