"""The compiled OCP's structured derivatives (``ocp.derivatives``): the
Hessian of the Lagrangian and the constraints' Jacobian against CasADi's
automatic ones, on seeded random points and multipliers."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from centroidal_lpg.ocp import CentroidalOcp, OcpSettings

INTERVALS = 8
HORIZON_S = 1.6

CASES = {
    "wrench, fatrop": dict(control="wrench"),
    "forces, fatrop": dict(control="forces"),
    "linear cone, ipopt": dict(control="wrench", wrench_cone="linear", linear_cone_rows=96, solver="ipopt"),
    "proxy on Gauss nodes": dict(control="wrench", proxy_nodes="gauss"),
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


def test_compiled_per_term_costs_are_the_interpreted_ones(robot, sequence, quick_compiles):
    compiled = CentroidalOcp(robot, OcpSettings(control="wrench", compiled=True), INTERVALS)
    automatic = CentroidalOcp(robot, OcpSettings(control="wrench"), INTERVALS)
    mine, theirs = compiled.solve(sequence, horizon=HORIZON_S), automatic.solve(sequence, horizon=HORIZON_S)
    assert mine.iterations == theirs.iterations
    for name, value in theirs.cost_terms.items():
        assert mine.cost_terms[name] == pytest.approx(value, rel=1e-9, abs=1e-12)
