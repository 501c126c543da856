"""The soft-constrained QP (``qp.SoftQp``) against a converged reference: scipy's SLSQP on the same problem
written with explicit slack variables, on random strictly convex problems whose soft rows can be met (the
exact-penalty path, no slacks) and whose soft rows must be violated (the slack path)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize

from asnmpc.control.solver.qp import SoftQp

NV, NS, NH, L1, L2 = 6, 3, 2, 2.0, 0.5


def _problem(rng: np.random.Generator, soft_offset: float):
    M = rng.normal(size=(NV, NV))
    H = M @ M.T + NV * np.eye(NV)
    f = rng.normal(size=NV) * 3.0
    G, C = rng.normal(size=(NS, NV)), rng.normal(size=(NH, NV))
    b = rng.uniform(0.0, 1.0, size=NS) + soft_offset  # soft_offset < 0: d = 0 violates every soft row
    cl, cu = -rng.uniform(1.0, 2.0, size=NH), rng.uniform(1.0, 2.0, size=NH)
    lb, ub = -rng.uniform(0.5, 1.5, size=NV), rng.uniform(0.5, 1.5, size=NV)
    return H, f, lb, ub, G, b, C, cl, cu


def _reference(H, f, lb, ub, G, b, C, cl, cu) -> tuple[np.ndarray, np.ndarray]:
    """min 0.5 d'Hd + f'd + sum(l1 s + 0.5 l2 s^2) over (d, s) with G d - s <= b, s >= 0, cl <= C d <= cu and the box."""
    def cost(z):
        d, s = z[:NV], z[NV:]
        return 0.5 * d @ H @ d + f @ d + L1 * s.sum() + 0.5 * L2 * s @ s

    def grad(z):
        d, s = z[:NV], z[NV:]
        return np.concatenate([H @ d + f, L1 + L2 * s])

    cons = [{"type": "ineq", "fun": lambda z: b - G @ z[:NV] + z[NV:], "jac": lambda z: np.hstack([-G, np.eye(NS)])},
            {"type": "ineq", "fun": lambda z: cu - C @ z[:NV], "jac": lambda z: np.hstack([-C, np.zeros((NH, NS))])},
            {"type": "ineq", "fun": lambda z: C @ z[:NV] - cl, "jac": lambda z: np.hstack([C, np.zeros((NH, NS))])}]
    bounds = [*zip(lb, ub), *[(0.0, None)] * NS]
    z0 = np.concatenate([np.zeros(NV), np.maximum(-b, 0.0)])  # feasible: d = 0 with the slack it needs
    r = minimize(cost, z0, jac=grad, bounds=bounds, constraints=cons, method="SLSQP", options={"ftol": 1e-12, "maxiter": 500})
    assert r.success, r.message
    return r.x[:NV], r.x[NV:]


@pytest.mark.parametrize("soft_offset, slack_path", [(0.5, False), (-3.0, True)])
def test_soft_qp_matches_the_explicit_slack_qp(soft_offset, slack_path):
    rng = np.random.default_rng(7)
    qp = SoftQp(NV, NS, NH, L1, L2, 1000, 1.0)
    paths = set()
    for _ in range(20):
        data = _problem(rng, soft_offset)
        qp.reset()
        sol = qp.solve(*data)
        d_ref, s_ref = _reference(*data)
        assert sol.exitflag >= 0
        assert np.allclose(sol.d, d_ref, atol=1e-6), (sol.d, d_ref)
        assert np.allclose(sol.s, s_ref, atol=1e-6), (sol.s, s_ref)
        paths.add(sol.with_slacks)
    assert slack_path in paths  # the path the offset is meant to exercise ran
