"""The SNMPC and its structured RTI solver: oracles, UPH semantics, run-time parameters, safeguards."""

import dataclasses

import numpy as np
import pytest

from asnmpc.control.mpc import Mpc
from asnmpc.control.settings import MpcSettings
from asnmpc.control.solver.converged import solve_converged
from asnmpc.control.solver.rti import StructuredRti
from asnmpc.errors import UserError
from asnmpc.paths import cache_home
from asnmpc.sim.simulator import ClosedLoop, SimSettings, initial_state
from asnmpc.track.library import TrackLibrary
from asnmpc.track.reference import Planner
from asnmpc.vehicle.model import step_function

SIGMA = np.array([0.8, 0.35, 0.035])


@pytest.fixture(scope="module")
def settings():
    return MpcSettings()


@pytest.fixture(scope="module")
def rti_s(settings):
    from asnmpc.vehicle.params import VehicleParams

    return StructuredRti(VehicleParams(), settings, cache_home() / "solvers", stochastic=True)


@pytest.fixture(scope="module")
def rti_n(settings):
    from asnmpc.vehicle.params import VehicleParams

    return StructuredRti(VehicleParams(), settings, cache_home() / "solvers", stochastic=False)


@pytest.fixture(scope="module")
def corner():
    """A state in a corner of monteblanco, its reference window and a plan."""
    from asnmpc.vehicle.ggv import Ggv
    from asnmpc.vehicle.params import VehicleParams

    vp = VehicleParams()
    track = TrackLibrary(cache_home() / "no-user-tracks").load("monteblanco", Ggv(vp.ggv))
    x0 = initial_state(track, 1500.0, vp)  # R 48 m at 16.4 m/s
    ref = Planner(track, 39, 0.08).window(*x0[:3])
    U = np.tile([[0.3], [0.02]], (1, 38))
    return x0, ref, U


def _refs(ref):
    return ref.x, ref.y, ref.yaw, ref.v


def _fd_check(rti, x0, ref, U_flat, n_u):
    ref = _refs(ref)
    rti.linearize(x0, U_flat, 0.42, n_u, SIGMA, ref)
    dZ, dg = rti.dZ.copy(), rti.dg.copy()
    eps = 1e-6
    err_z = err_g = 0.0
    for j in range(U_flat.size):
        e = np.zeros_like(U_flat)
        e[j] = eps
        rti.linearize(x0, U_flat + e, 0.42, n_u, SIGMA, ref)
        Zp, gp = rti.Z.copy(), rti.g.copy()
        rti.linearize(x0, U_flat - e, 0.42, n_u, SIGMA, ref)
        Zm, gm = rti.Z.copy(), rti.g.copy()
        err_z = max(err_z, np.max(np.abs((Zp - Zm) / (2 * eps) - dZ[:, :, j])) / (1 + np.max(np.abs(dZ[:, :, j]))))
        err_g = max(err_g, np.max(np.abs((gp - gm) / (2 * eps) - dg[:, j])) / (1 + np.max(np.abs(dg[:, j]))))
    return err_z, err_g


@pytest.mark.parametrize("n_u", [1, 12, 38])
def test_structured_jacobian_matches_finite_differences(rti_s, corner, n_u):
    x0, ref, U = corner
    rng = np.random.default_rng(n_u)
    U_flat = U.ravel(order="F") + rng.normal(size=76) * np.tile([0.5, 0.02], 38)
    err_z, err_g = _fd_check(rti_s, x0, ref, U_flat, n_u)
    assert err_z < 1e-6 and err_g < 1e-6


def test_nmpc_jacobian_matches_finite_differences(rti_n, corner):
    x0, ref, U = corner
    err_z, err_g = _fd_check(rti_n, x0, ref, U.ravel(order="F"), 0)
    assert err_z < 1e-6 and err_g < 1e-6


def test_controller_h_is_the_ggv_table_with_braking_at_the_high_speed_limit(vehicle):
    """The controller's h against Ggv.h of the vehicle's table with the braking limit at its high-speed
    value everywhere (the authors' choice); the gradient against central differences."""
    import dataclasses

    from asnmpc.control.solver.condensed import h_function
    from asnmpc.vehicle.ggv import Ggv

    f = h_function(vehicle, brake_at_high_limit=True).map(4000)

    def h_of(X, grad=False):
        h, dh = f(X.T)
        return (np.asarray(h).ravel(), np.asarray(dh).T) if grad else (np.asarray(h).ravel(), None)

    rng = np.random.default_rng(3)
    X = np.zeros((4000, 8))
    X[:, 3] = rng.uniform(5.0, 20.0, 4000)  # v_lon across the 11.11-12 m/s band
    X[:, 5] = rng.uniform(-0.5, 0.5, 4000)
    X[:, 7] = rng.uniform(-4.5, 3.0, 4000)
    h, dh = h_of(X, grad=True)
    v, a = X[:, 3], X[:, 7]
    g = vehicle.ggv
    table = Ggv(dataclasses.replace(g, ax_min_low_mps2=g.ax_min_high_mps2))
    assert np.allclose(h, table.h(a, v * X[:, 5], v), rtol=1e-12)
    band = (v > g.v_switch_mps) & (v < g.v_switch_high_mps)
    assert band.sum() > 100
    eps = 1e-6
    for i in (3, 5, 7):
        e = np.zeros(8)
        e[i] = eps
        fd = (h_of(X + e)[0] - h_of(X - e)[0]) / (2 * eps)
        smooth = (np.sign(a + e[7]) == np.sign(a - e[7])) & (np.abs(v - g.v_switch_mps) > 2 * eps) & (np.abs(v - g.v_switch_high_mps) > 2 * eps)
        assert np.allclose(fd[smooth], dh[smooth, i], atol=1e-6)


def test_sigma_zero_gives_the_nmpc(rti_s, rti_n, corner):
    x0, ref, U = corner
    rs = rti_s.step(x0, *_refs(ref), U, 0.42, 25, np.zeros(3))
    rn = rti_n.step(x0, *_refs(ref), U, 0.0, 0, np.zeros(3))
    assert np.all(rs.var_h < 1e-20)  # zero up to rounding of the projection rows
    assert np.allclose(rs.U, rn.U, atol=1e-9)
    assert np.allclose(rs.g, rn.g, atol=1e-12)


def test_uph_zero_gives_the_nmpc_even_with_noise(rti_s, rti_n, corner):
    x0, ref, U = corner
    rs = rti_s.step(x0, *_refs(ref), U, 0.42, 0, SIGMA)
    rn = rti_n.step(x0, *_refs(ref), U, 0.0, 0, np.zeros(3))
    assert np.allclose(rs.U, rn.U, atol=1e-9)


def test_the_fixed_step_is_the_full_step_of_the_same_qp(rti_s, settings, corner):
    """``globalization=fixed-step`` takes the whole QP step where the line search shortens it to alpha: from the
    same plan, its step is the line search's divided by alpha (plans far from the solution make it backtrack)."""
    from asnmpc.vehicle.params import VehicleParams

    fixed = StructuredRti(VehicleParams(), dataclasses.replace(settings, globalization="fixed-step"), cache_home() / "solvers", stochastic=True)
    x0, ref, U = corner
    alphas = []
    for speed, scale in ((1.0, 1.0), (0.5, 0.0), (0.5, 1.0), (0.5, 3.0)):  # at the corner's speed, and at half of it
        x, plan = x0 * np.where(np.arange(x0.size) == 3, speed, 1.0), U * scale
        ls = rti_s.step(x, *_refs(ref), plan, 0.42, 25, SIGMA)
        fx = fixed.step(x, *_refs(ref), plan, 0.42, 25, SIGMA)
        assert fx.alpha == 1.0 and fx.status in ("ok", "infeasible")
        np.testing.assert_allclose(fx.U - plan, (ls.U - plan) / ls.alpha, rtol=0, atol=1e-7)
        alphas.append(ls.alpha)
    assert min(alphas) < 1.0 and max(alphas) == 1.0, alphas


@pytest.mark.parametrize("n_u", [5, 25, 38])
def test_uph_semantics(rti_s, corner, vehicle, n_u):
    """Samples and PCE below n_u, the expectation continued nominally from E[x_{n_u}] after it; the
    line search's value rollout and the linearisation agree."""
    x0, ref, U = corner
    U_flat = U.ravel(order="F")
    rti_s.linearize(x0, U_flat, 0.42, n_u, SIGMA, _refs(ref))
    Z, var = rti_s.Z.copy(), rti_s.var_h.copy()
    _, g, var_v, Z_v, Xs = rti_s.evaluate(x0, U_flat, 0.42, n_u, SIGMA, _refs(ref))
    assert np.allclose(Z, Z_v, rtol=1e-12, atol=1e-12) and np.allclose(g, rti_s.g, rtol=1e-10) and np.allclose(var_v, var, rtol=1e-9, atol=1e-15)
    a0 = rti_s.pce.A[0]
    for k in range(n_u + 1):
        assert np.allclose(Z[k], a0 @ Xs[k], atol=1e-10)
    f = step_function(vehicle, 0.08)
    z = Z[n_u]
    for k in range(n_u, 38):
        z = np.array(f(z, U[:, k])).ravel()
        assert np.allclose(Z[k + 1], z, atol=1e-9)
    # Var[h] on nodes 1..n_u-1 only (index k-1 is node k).
    assert np.all(var[: n_u - 1] > 0)
    assert np.all(var[n_u - 1 :] == 0)


def test_kappa_and_uph_change_at_run_time_without_rebuild(vehicle, corner, settings):
    mpc = Mpc(vehicle, settings, cache_home() / "solvers", stochastic=True)
    functions = (mpc.rti._fc.f, mpc.rti._fv.f)
    x0, ref, U = corner
    U_flat = U.ravel(order="F")
    mpc.set_params(kappa=0.2, n_u=25, sigma_w=SIGMA)
    mpc.rti.linearize(x0, U_flat, mpc.kappa, mpc.n_u, mpc.sigma_w, _refs(ref))
    g1, var = mpc.rti.g.copy(), mpc.rti.var_h.copy()
    mpc.set_params(kappa=1.5)
    mpc.rti.linearize(x0, U_flat, mpc.kappa, mpc.n_u, mpc.sigma_w, _refs(ref))
    g2 = mpc.rti.g.copy()
    sd = np.sqrt(var + settings.var_eps) - np.sqrt(settings.var_eps)
    assert np.allclose(g2 - g1, 1.3 * sd, atol=1e-12)
    assert np.any(g2 - g1 > 1e-3)
    mpc.set_params(n_u=5)
    mpc.rti.linearize(x0, U_flat, mpc.kappa, mpc.n_u, mpc.sigma_w, _refs(ref))
    assert np.all(mpc.rti.var_h[4:] == 0) and np.all(mpc.rti.var_h[:4] > 0)
    assert (mpc.rti._fc.f, mpc.rti._fv.f) == functions


@pytest.mark.parametrize("bad", [{"kappa": -0.1}, {"n_u": 39}, {"n_u": -1}, {"sigma_w": [0.1, -0.2, 0.0]}, {"sigma_w": [0.1, 0.2]}])
def test_bad_parameters_are_clear_errors(vehicle, settings, bad):
    mpc = Mpc(vehicle, settings, cache_home() / "solvers", stochastic=True)
    with pytest.raises(UserError):
        mpc.set_params(**bad)


def test_a_failed_call_falls_back_and_the_next_recovers(vehicle, settings, corner):
    x0, ref, _ = corner
    mpc = Mpc(vehicle, settings, cache_home() / "solvers", stochastic=True)
    mpc.set_params(sigma_w=SIGMA)
    mpc.reset(x0)
    u0, info0 = mpc.step(x0, ref)
    assert info0.status == "ok"
    plan = mpc.U.copy()
    bad = x0.copy()
    bad[3] = np.nan
    u1, info1 = mpc.step(bad, ref)
    assert info1.status == "nan" and info1.values["fallback"] == 1.0
    expected = 0.75 * plan[:, 0] + 0.25 * plan[:, 1]  # the plan shifted by 0.02 s of 0.08 s
    assert np.allclose(u1, expected)
    u2, info2 = mpc.step(x0, ref)
    assert info2.status == "ok" and np.all(np.isfinite(u2))


def test_rti_stays_close_to_the_converged_solution_in_closed_loop(vehicle, settings):
    """Drive 6 s with the RTI; every 0.5 s compare its first control with the converged GN-SQP's."""
    from asnmpc.vehicle.ggv import Ggv

    track = TrackLibrary(cache_home() / "no-user-tracks").load("modena", Ggv(vehicle.ggv))
    mpc = Mpc(vehicle, dataclasses.replace(settings, sigma_w=list(SIGMA)), cache_home() / "solvers", stochastic=True)
    gaps = []

    class Probe:
        name, horizon = "probe", mpc.horizon

        def reset(self, x0):
            mpc.reset(x0)
            self.k = 0

        def step(self, x, ref):
            warm = mpc.U.copy()
            u, info = mpc.step(x, ref)
            if self.k % 25 == 0 and self.k > 0:
                from asnmpc.control.mpc import shift_plan

                r, _ = solve_converged(mpc.rti, x, *_refs(ref), shift_plan(warm, 0.25), mpc.kappa, mpc.n_u, mpc.sigma_w)
                gaps.append(np.abs(r.U[:, 0] - u))
            self.k += 1
            return u, info

    ClosedLoop(track, vehicle, Probe(), SimSettings(duration_s=6.0, start_s=600.0)).run()
    gaps = np.array(gaps)
    assert len(gaps) >= 10
    assert np.max(gaps[:, 0]) < 0.1  # jerk, m/s^3
    assert np.max(gaps[:, 1]) < 0.005  # steering rate, rad/s


def _verdicts(tmp_path, N, n_s, first_far=3):
    """The compiled and the numpy verdict, bound to the same random buffers."""
    from asnmpc.control.solver.verdict import Limits, Verdict

    Z, g, Xs = np.zeros((N + 1, 8)), np.zeros(N), np.zeros((N + 1, n_s, 8))
    limits = Limits(first_far, 0.5, 1.0, float(np.tan(0.6)))
    both = [Verdict(N, n_s, Z, g, Xs, limits, tmp_path, ["-O3"], enabled) for enabled in (True, False)]
    assert [v.mode for v in both] == ["compiled", "interpreted"]
    return Z, g, Xs, both


def test_divergence_test_is_the_sideslip_angle_without_an_arctangent(tmp_path):
    """On random samples, |v_lat| > tan(beta_max) v_lon with v_lon >= v_lon_min says what |atan2(v_lat, v_lon)| >
    beta_max says (away from rounding at the limit), in C and in numpy; a NaN speed counts as diverged."""
    from asnmpc.control.solver.verdict import DIVERGED

    beta_max, v_min = 0.6, 1.0
    Z, g, Xs, both = _verdicts(tmp_path, 6, 10)
    rng = np.random.default_rng(5)
    outcomes = []
    for _ in range(2000):
        n_u = int(rng.integers(0, 4))
        Xs[:] = rng.normal(size=Xs.shape)
        Xs[..., 3] = rng.uniform(0.999, 30.0, Xs.shape[:2])
        width = rng.uniform(0.58, 0.7)
        Xs[..., 4] = np.tan(rng.uniform(-width, width, Xs.shape[:2])) * Xs[..., 3]
        beta = np.abs(np.arctan2(Xs[: n_u + 1, :, 4], Xs[: n_u + 1, :, 3]))
        if np.min(np.abs(beta - beta_max)) < 1e-9:
            continue
        expected = n_u > 0 and bool(np.any(beta > beta_max) or np.any(Xs[: n_u + 1, :, 3] < v_min))
        assert [bool(v(0.0, n_u) & DIVERGED) for v in both] == [expected, expected]
        outcomes.append(expected)
    assert 0.2 < np.mean(outcomes) < 0.8
    Xs[:] = 0.0
    Xs[..., 3] = 20.0
    assert [v(0.0, 2) for v in both] == [0, 0]
    for state in (3, 4):
        Xs[1, 4, state] = np.nan
        assert [v(0.0, 2) & DIVERGED for v in both] == [DIVERGED, DIVERGED]
        Xs[1, 4, state] = 20.0 if state == 3 else 0.0


def test_the_compiled_verdict_is_numpys(tmp_path):
    """Random plans with slack near the tolerance, NaN in g, Z or the merit, every first infeasible node: the C
    verdict gives numpy's flags and slacks, NaN included."""
    rng = np.random.default_rng(11)
    for first_far in (1, 3, 7):
        Z, g, Xs, (fast, slow) = _verdicts(tmp_path, 6, 4, first_far)
        for trial in range(3000):
            Z[:] = rng.normal(size=Z.shape)
            g[:] = rng.uniform(0.0, 1.8, g.shape)
            Xs[:] = 0.0
            Xs[..., 3] = rng.uniform(0.5, 30.0, Xs.shape[:2])
            Xs[..., 4] = rng.normal(0, 5.0, Xs.shape[:2])
            merit = float(rng.normal())
            pick = trial % 5
            if pick == 1:
                g[rng.integers(g.size)] = np.nan
            elif pick == 2:
                Z[rng.integers(Z.shape[0]), rng.integers(8)] = np.inf
            elif pick == 3:
                merit = np.nan
            n_u = int(rng.integers(0, 7))
            flags = fast(merit, n_u), slow(merit, n_u)
            assert flags[0] == flags[1], (trial, flags)
            if not flags[0] & 1:
                np.testing.assert_array_equal(fast.slack, slow.slack)
