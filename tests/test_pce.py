"""PCE: exact moments of degree-2 polynomials, and h against Monte Carlo on a short propagation."""

import numpy as np
import pytest

from asnmpc.control.pce import Pce, hammersley_normal, hermite_basis, multi_indices
from asnmpc.vehicle.ggv import Ggv
from asnmpc.vehicle.model import step_function


def test_basis_size_and_orthonormality():
    idx = multi_indices(3, 2)
    assert len(idx) == 10 and idx[0] == (0, 0, 0)
    w = np.random.default_rng(0).standard_normal((400_000, 3))
    phi = hermite_basis(w, idx)
    gram = phi.T @ phi / len(w)
    assert np.allclose(gram, np.eye(10), atol=0.02)


def test_hammersley_points_are_finite_and_distinct():
    w = hammersley_normal(10, 3)
    assert w.shape == (10, 3) and np.all(np.isfinite(w))
    assert len({tuple(r) for r in np.round(w, 9)}) == 10


@pytest.mark.parametrize("seed", range(5))
def test_mean_and_variance_of_quadratics_are_exact(seed):
    """f(w) = a + b.w + w'Cw with w ~ N(0, I): E = a + tr C, Var = |b|^2 + 2 tr(C^2)."""
    rng = np.random.default_rng(seed)
    a, b = rng.normal(), rng.normal(size=3)
    C = rng.normal(size=(3, 3))
    C = 0.5 * (C + C.T)
    pce = Pce.build()
    f = a + pce.w @ b + np.einsum("ij,jk,ik->i", pce.w, C, pce.w)
    mean, var = pce.mean_var(f)
    assert mean == pytest.approx(a + np.trace(C), abs=1e-10)
    assert var == pytest.approx(b @ b + 2 * np.trace(C @ C), abs=1e-9)


def test_h_after_short_propagation_matches_monte_carlo(vehicle):
    """Samples of (v_lon, v_lat, psi_dot) around a cornering state, 3 steps of 0.08 s."""
    ggv = Ggv(vehicle.ggv)
    step = step_function(vehicle, 0.08).map(20_000)
    x0 = np.array([0, 0, 0, 15.0, 0.2, 0.3, 0.05, 1.0])
    sigma = np.array([0.5, 0.3, 0.03])

    def propagate(w):
        X = np.tile(x0, (len(w), 1))
        X[:, 3:6] += w * sigma
        f = step if len(w) == 20_000 else step_function(vehicle, 0.08).map(len(w))
        Xt = X.T
        for _ in range(3):
            Xt = np.array(f(Xt, np.array([0.5, 0.05])))
        X = Xt.T
        return ggv.h(X[:, 7], X[:, 3] * X[:, 5], X[:, 3])

    pce = Pce.build()
    mean, var = pce.mean_var(propagate(pce.w))
    mc = propagate(np.random.default_rng(3).standard_normal((20_000, 3)))
    assert mean == pytest.approx(mc.mean(), rel=0.01)
    assert np.sqrt(var) == pytest.approx(mc.std(), rel=0.05)
