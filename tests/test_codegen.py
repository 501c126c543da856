"""Generated code: the compiled library is cached and reused across processes; the interpreted
fallback gives the same controls."""

import json
import subprocess
import sys

import numpy as np
import pytest

from asnmpc.control.settings import MpcSettings
from asnmpc.control.solver.rti import StructuredRti
from asnmpc.vehicle.params import VehicleParams

SCRIPT = """
import json, sys, time
from asnmpc.control.settings import MpcSettings
from asnmpc.control.solver.rti import StructuredRti
from asnmpc.vehicle.params import VehicleParams
rti = StructuredRti(VehicleParams(), MpcSettings(N=12), sys.argv[1], stochastic=True)
print(json.dumps(rti.build))
"""


def _build_in_subprocess(cache, env=None):
    out = subprocess.run([sys.executable, "-c", SCRIPT, str(cache)], capture_output=True, text=True, check=True, env=env, timeout=600)
    return json.loads(out.stdout.strip().splitlines()[-1]), out.stderr


def test_second_process_reuses_the_compiled_library(tmp_path):
    first, _ = _build_in_subprocess(tmp_path)
    assert first["mode"] == "compiled" and first["build_s"] > 0
    mtime = (tmp_path / first["path"].split("/")[-1]).stat().st_mtime_ns
    second, _ = _build_in_subprocess(tmp_path)
    assert second["mode"] == "compiled" and second["path"] == first["path"] and second["build_s"] == 0.0
    assert (tmp_path / first["path"].split("/")[-1]).stat().st_mtime_ns == mtime
    assert not list(tmp_path.glob(".build-*"))


def test_without_a_compiler_it_runs_interpreted_and_says_so(tmp_path):
    import os

    env = dict(os.environ, CC="no-such-compiler-xyz")
    info, stderr = _build_in_subprocess(tmp_path, env)
    assert info["mode"] == "interpreted"
    assert "no C compiler" in stderr
    assert not list(tmp_path.glob("*.so"))


def test_interpreted_gives_the_same_controls(tmp_path):
    vp = VehicleParams()
    s = MpcSettings(N=12)
    compiled = StructuredRti(vp, s, tmp_path, stochastic=True)
    interpreted = StructuredRti(vp, MpcSettings(N=12, compile=False), tmp_path, stochastic=True)
    assert compiled.build["mode"] == "compiled" and interpreted.build["mode"] == "interpreted"
    x0 = np.array([0, 0, 0.1, 18.0, 0.2, 0.25, 0.05, 0.5])
    ref = (np.arange(13) * 1.5, 0.05 * np.arange(13) ** 2, 0.1 * np.arange(13) * 0.08 * 3, np.full(13, 18.5))
    U = np.zeros((2, 12))
    for _ in range(3):
        a = compiled.step(x0, *ref, U, 0.42, 8, np.array([0.8, 0.35, 0.035]))
        b = interpreted.step(x0, *ref, U, 0.42, 8, np.array([0.8, 0.35, 0.035]))
        assert np.allclose(a.U, b.U, atol=1e-10, rtol=0)
        U = a.U


def _structure_mask(rows):
    """(8, 8) mask of the entries that ``chain_rows``' (copy, lo, hi) rows multiply; the copied diagonal too."""
    mask = np.zeros((8, 8), dtype=bool)
    for r, (copy, lo, hi) in enumerate(rows):
        mask[r, lo:hi] = True
        mask[r, r] |= bool(copy)
    return mask


def test_chain_rows_hold_every_nonzero_of_the_step_jacobian():
    """Outside the (copy, lo, hi) rows the RK4 step's A is exactly zero, and a copied diagonal is exactly one,
    at random states and inputs; the structure is the EDGAR model's (positions and heading drive the
    positions only, the steering angle and the acceleration themselves only)."""
    from asnmpc.control.solver.trajectory import chain_rows, step_with_jacobians

    vp = VehicleParams()
    rows = chain_rows(vp, 0.08)
    mask = _structure_mask(rows)
    step = step_with_jacobians(vp, 0.08)
    rng = np.random.default_rng(3)
    for _ in range(20):
        x = np.array([*rng.normal(size=3) * 50, rng.uniform(5, 40), rng.normal() * 0.5, rng.normal() * 0.3, rng.normal() * 0.1, rng.normal() * 2])
        A = np.asarray(step(x, rng.normal(size=2))[1])
        assert not A[~mask].any()
        for r, (copy, _, _) in enumerate(rows):
            if copy:
                assert A[r, r] == 1.0
    assert mask.sum() == 37 and [tuple(r) for r in rows[6:]] == [(1, 0, 0), (1, 0, 0)]


def _condensers(tmp_path, structure, N=12, n_s=10):
    """A compiled Condenser and its numpy fallback on the same random step Jacobians and weights: dense ones (rows
    that skip nothing) or with the model's structure (its zeros and ones)."""
    from asnmpc.control.solver.condense import Condenser
    from asnmpc.control.solver.trajectory import chain_rows

    rng = np.random.default_rng(0)
    data = {k: rng.normal(size=n) for k, n in (("As", 64 * n_s * N), ("Bs", 16 * n_s * N), ("Az", 64 * N), ("Bz", 16 * N),
                                               ("W", 8 * n_s * N), ("dhz", 8 * N), ("vcoef", 2 * N), ("sqrt_mu", N))}
    data["As"] *= 0.3  # keep the chained products of order one
    data["Az"] *= 0.3
    rows = np.tile([0, 0, 8], (8, 1)) if structure == "dense" else chain_rows(VehicleParams(), 0.08)
    if structure == "model":  # column-major 8 x 8 blocks: the model's zeros and ones
        mask = _structure_mask(rows)
        for key in ("As", "Az"):
            blocks = data[key].reshape(-1, 8, 8).transpose(0, 2, 1)
            blocks[:, ~mask] = 0.0
            for r, (copy, _, _) in enumerate(rows):
                if copy:
                    blocks[:, r, r] = 1.0
            data[key] = np.ascontiguousarray(blocks.transpose(0, 2, 1)).ravel()
    a0, sqrt_wy = rng.normal(size=n_s), rng.uniform(0.1, 1.0, size=(N, 4))
    wu = rng.uniform(0.1, 1.0, size=2 * N)
    args = (data["As"], data["Bs"], data["Az"], data["Bz"], data["W"], data["dhz"], data["vcoef"], data["sqrt_mu"], rows, wu)
    c = Condenser(N, n_s, a0, sqrt_wy, *args, tmp_path, ["-O3"])
    p = Condenser(N, n_s, a0, sqrt_wy, *args, tmp_path, ["-O3"], enabled=False)
    assert (c.mode, p.mode) == ("compiled", "interpreted")
    return c, p


@pytest.mark.parametrize("structure", ["dense", "model"])
def test_compiled_recursion_matches_numpy(tmp_path, structure):
    """condense.c against its numpy fallback for every kind of UPH (none, one node, inside the horizon, the whole
    horizon), columns past each node's controls zero, and the Gauss-Newton Hessian J'J + diag(w_u) (symmetric)."""
    N = 12
    c, p = _condensers(tmp_path, structure, N)
    for n_u in (0, 1, 5, N):
        c(n_u)
        p(n_u)
        for name in ("dZ", "dg", "J", "H"):
            a, b = getattr(c, name), getattr(p, name)
            assert np.allclose(a, b, rtol=1e-12, atol=1e-12), (n_u, name)
        for k in range(N + 1):
            assert not c.dZ[k, :, 2 * k :].any()
        assert np.abs(c.dZ).max() > 0.1
        assert np.array_equal(c.H, c.H.T)


@pytest.mark.filterwarnings("ignore:invalid value encountered in matmul:RuntimeWarning")  # inf times J's zeros
def test_compiled_qp_data_matches_numpy(tmp_path):
    """The QP's gradient and constraints from condense.c against numpy's (``SoftQp.load``'s layout) at a random
    plan, and its finiteness verdict: an infinite residual, a NaN g or a NaN in the Hessian's inputs each fail it."""
    from asnmpc.control.solver.qp import SoftQp

    N, n_s = 12, 10
    rng = np.random.default_rng(1)
    U, res, g, Z = rng.normal(size=2 * N), rng.normal(size=5 * N), rng.uniform(0, 2, size=N), rng.normal(size=(N + 1, 8))
    u_lb, u_ub = np.tile([-8.0, -0.3], N), np.tile([6.0, 0.3], N)
    c, p = _condensers(tmp_path, "model", N, n_s)
    qps = [SoftQp(2 * N, N, N, 1.0, 1.0, 100, 1.0) for _ in range(2)]
    for cond, qp in zip((c, p), qps):
        cond.bind_qp(U, res, g, Z, u_lb, u_ub, 0.61, qp)
        cond(5)
    assert c.qp_data() and p.qp_data()
    assert np.allclose(c.f, p.f, rtol=1e-12, atol=1e-12) and np.abs(c.f).max() > 0.1
    assert np.allclose(qps[0].A_hard, qps[1].A_hard, rtol=1e-12, atol=1e-12)  # dg and dZ: the recursions' rounding
    assert np.array_equal(qps[0].A_hard[:N], c.dg) and np.array_equal(qps[0].A_hard[N:], c.dZ[1:, 6])
    assert np.array_equal(qps[0].bu_hard, qps[1].bu_hard) and np.array_equal(qps[0].bl_hard, qps[1].bl_hard)
    assert np.array_equal(qps[0].bu_hard[2 * N : 3 * N], 1.0 - g) and np.array_equal(qps[0].bl_hard[3 * N :], -0.61 - Z[1:, 6])
    for bad in (lambda: res.__setitem__(7, np.inf), lambda: g.__setitem__(3, np.nan)):
        bad()
        assert not c.qp_data() and not p.qp_data()
        res[:], g[:] = np.nan_to_num(res, posinf=1.0), np.nan_to_num(g, nan=0.5)
        assert c.qp_data() and p.qp_data()
    c.H[4, 4] = np.nan
    assert not c.qp_data()


def test_native_code_is_cached_per_cpu(monkeypatch, tmp_path):
    """A library built with -march=native, generated or from a C source, is keyed by the CPU's model and flags:
    another CPU (one flag more) builds its own; portable flags give one key on every CPU."""
    import casadi as ca

    import asnmpc.native as native
    from asnmpc.control.solver.condense import SOURCE

    x = ca.SX.sym("x")
    f = ca.Function("f", [x], [x * x])
    keys = {}
    for cpu in ("EPYC x86_64 fpu sse2 avx2 fma", "EPYC x86_64 fpu sse2 avx2 fma avx512f"):
        monkeypatch.setattr(native, "cpu_identity", lambda cpu=cpu: cpu)
        keys[cpu] = (native.cache_key(f, ["-O3", "-march=native"]), native.cache_key(f, ["-O3"]))
        keys[cpu + " C"] = (native.compiled_source(SOURCE, tmp_path, ["-O3", "-march=native"]), native.compiled_source(SOURCE, tmp_path, ["-O3"]))
    (native_a, plain_a), (lib_native_a, lib_plain_a), (native_b, plain_b), (lib_native_b, lib_plain_b) = keys.values()
    assert native_a != native_b and plain_a == plain_b and native_a != plain_a
    assert lib_native_a != lib_native_b and lib_plain_a == lib_plain_b and lib_native_a.is_file() and lib_native_b.is_file()


@pytest.mark.parametrize("jacobians", [True, False])
def test_batched_step_matches_casadis_map(tmp_path, jacobians):
    """The structure-of-arrays C of the RK4 step (``batch``, via ``batched_step``) against casadi's map of the same
    step on 10 random samples under one control: the states and the Jacobians to rounding, in the map's layout,
    also inside an MX graph that uses the states only."""
    import casadi as ca

    from asnmpc.control.solver.trajectory import batched_step

    vp, n_s = VehicleParams(), 10
    batched, objects = batched_step(vp, 0.08, n_s, "test_step", jacobians, tmp_path, ["-O3"])
    mapped, none = batched_step(vp, 0.08, n_s, "test_step_map", jacobians, tmp_path, ["-O3"], enabled=False)
    assert batched.is_a("External") and objects[0].is_file() and none == [] and not mapped.is_a("External")
    rng = np.random.default_rng(3)
    X = np.array([0, 0, 0.1, 20.0, 0.3, 0.2, 0.05, 1.0])[:, None] + rng.normal(size=(8, n_s)) * [[1], [1], [0.1], [2], [0.5], [0.2], [0.05], [1]]
    u = np.array([1.5, -0.1])
    got, want = batched(X, u), mapped(X, u)
    for a, b in zip(got, want):
        assert a.sparsity() == b.sparsity()
        assert np.allclose(np.array(a), np.array(b), rtol=1e-13, atol=1e-13)
    assert np.abs(np.array(got[0]) - X).max() > 0.1  # the states moved
    if jacobians:
        assert np.abs(np.array(got[1])).max() > 0.5
    x_sym = ca.MX.sym("X", 8, n_s)
    only_states = ca.Function("only_states", [x_sym], [batched(x_sym, u)[0]])
    assert np.allclose(np.array(only_states(X)), np.array(want[0]), rtol=1e-13, atol=1e-13)


def test_batch_source_takes_only_sx_functions():
    import casadi as ca

    from asnmpc.control.solver.batch import batch_source

    x = ca.MX.sym("x")
    with pytest.raises(ValueError, match="SX function"):
        batch_source(ca.Function("f", [x], [x * 2]), 4, "f4")
