"""The casadi function that propagates the PCE samples and the expected state and returns step Jacobians.

Inputs: ``x0`` (8) measured state, ``sigma`` (3) assumed std of (v_lon, v_lat, psi_dot), ``U`` (2, N)
controls, ``n_u`` the uncertainty propagation horizon in nodes (a run-time parameter, 0..N).

Outputs (dense, so that callers can bind fixed-size buffers): ``Xs`` (8, n_s (N+1)) samples, ``As`` (8, 8 n_s N) and ``Bs`` (8, 2 n_s N) their step
Jacobians, node-major; ``Z`` (8, N+1) the expected state E[x_k]; ``Az`` (8, 8 N), ``Bz`` (8, 2 N) the
nominal step Jacobians of E[x] beyond n_u. Samples are propagated only while k < n_u (a casadi
conditional skips them, leaving them frozen, so nothing past the UPH is computed); from n_u on the
expectation continues nominally from E[x_{n_u}] = A[0, :] X_{n_u}. The selection uses ``if_else``,
which stays finite when the unselected branch is not. The samples' step is compiled C that steps all samples
at once (``batched_step``, ``batch``) where a compiler is at hand, else casadi's map of the step.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import casadi as ca
import numpy as np

from asnmpc.control.solver.batch import batch_source
from asnmpc.native import compiled_text, object_file
from asnmpc.vehicle.model import NU, NX, rk4_step
from asnmpc.vehicle.params import VehicleParams

UNCERTAIN_STATES = (3, 4, 5)  # v_lon, v_lat, psi_dot
# Common-subexpression elimination: 3504 -> 3166 operations for the step with Jacobians.
_CSE = {"cse": True}


def step_with_jacobians(p: VehicleParams, Ts: float, name: str = "step_jac") -> ca.Function:
    """(x, u) -> (x_next, A = d x_next / dx, B = d x_next / du) for one RK4 step of ``Ts`` seconds."""
    x = ca.SX.sym("x", NX)
    u = ca.SX.sym("u", NU)
    xn = rk4_step(x, u, p, Ts)
    return ca.Function(name, [x, u], [xn, ca.jacobian(xn, x), ca.jacobian(xn, u)], _CSE)


def chain_rows(p: VehicleParams, Ts: float) -> np.ndarray:
    """How row r of a step Jacobian A = d x_next / dx acts on a sensitivity, from its structure: (NX, 3) int32
    rows (copy, lo, hi) with (A S)[r] = copy * S[r] + sum_{lo <= a < hi} A[r, a] S[a].

    ``copy`` is 1 where A[r, r] is the constant 1 and no nonzero precedes it in the row (then [lo, hi) spans the
    nonzeros after it); else [lo, hi) spans the row's nonzeros. Only structural zeros fall outside: the sum
    has the dense product's terms in the same order, less its exact zeros.
    """
    x, u = ca.SX.sym("x", NX), ca.SX.sym("u", NU)
    A = ca.jacobian(rk4_step(x, u, p, Ts), x)
    rows = np.zeros((NX, 3), dtype=np.int32)
    for r in range(NX):
        nz = [a for a in range(NX) if A.sparsity().has_nz(r, a)]
        copy = bool(nz) and nz[0] == r and A[r, r].is_one()
        rest = nz[1:] if copy else nz
        rows[r] = (int(copy), rest[0], rest[-1] + 1) if rest else (int(copy), 0, 0)
    return rows


def step_only(p: VehicleParams, Ts: float, name: str = "step_val") -> ca.Function:
    """(x, u) -> (x_next, 0, 0): the same RK4 step without Jacobians, for value-only rollouts."""
    x = ca.SX.sym("x", NX)
    u = ca.SX.sym("u", NU)
    return ca.Function(name, [x, u], [rk4_step(x, u, p, Ts), ca.SX.zeros(NX, NX), ca.SX.zeros(NX, NU)], _CSE)


def batched_step(p: VehicleParams, Ts: float, n_s: int, name: str, jacobians: bool, cache_dir: Path, flags: list[str],
                 enabled: bool = True) -> tuple[ca.Function, list[Path]]:
    """The RK4 step (with its Jacobians, or value-only) of ``n_s`` samples under one shared control, laid out as
    ``Function.map``'s (dense outputs): compiled from ``batch``'s structure-of-arrays C, returned with its object
    file, which the calling function's library links; or casadi's map (and no object) where nothing compiles."""
    step = step_with_jacobians(p, Ts) if jacobians else step_only(p, Ts)
    x, u = ca.SX.sym("x", NX), ca.SX.sym("u", NU)
    step = ca.Function(step.name(), [x, u], [ca.densify(o) for o in step(x, u)], _CSE)
    name = f"{name}_{hashlib.sha256(step.serialize().encode()).hexdigest()[:8]}"  # another vehicle, another symbol
    lib = compiled_text(name, batch_source(step, n_s, name, shared=(1,)), cache_dir, flags, enabled, keep_object=True)
    if lib is None:
        return step.map("step_s", "serial", n_s, [1], []), []
    return ca.external(name, str(lib)), [object_file(lib)]


def trajectory_function(p: VehicleParams, Ts: float, N: int, w: np.ndarray | None, A0: np.ndarray | None, name: str,
                        jacobians: bool = True, step_s: ca.Function | None = None) -> ca.Function:
    """Build the function described in the module docstring; ``w`` (n_s, 3) None means no samples (NMPC).

    With ``jacobians=False`` only the states are returned (``Xs``, ``Z``; ``Z`` alone for the NMPC), for
    the line search's cheap value evaluations. ``step_s``: the samples' step (``batched_step``; default
    casadi's map of the step).
    """
    step = step_with_jacobians(p, Ts) if jacobians else step_only(p, Ts)
    x0 = ca.MX.sym("x0", NX)
    sigma = ca.MX.sym("sigma", len(UNCERTAIN_STATES))
    U = ca.MX.sym("U", NU, N)
    n_u = ca.MX.sym("n_u")
    zero_A, zero_B = ca.DM.zeros(NX, NX), ca.DM.zeros(NX, NU)

    if w is None:
        z = x0
        Zs, Az, Bz = [z], [], []
        for k in range(N):
            z, A, B = step(z, U[:, k])
            Zs.append(z)
            Az.append(A)
            Bz.append(B)
        if not jacobians:
            return ca.Function(name, [x0, sigma, U, n_u], [ca.densify(ca.hcat(Zs))], ["x0", "sigma", "U", "n_u"], ["Z"])
        outs = [ca.densify(ca.hcat(m)) for m in (Zs, Az, Bz)]
        return ca.Function(name, [x0, sigma, U, n_u], outs, ["x0", "sigma", "U", "n_u"], ["Z", "Az", "Bz"])

    n_s = w.shape[0]
    if step_s is None:
        step_s = step.map("step_s", "serial", n_s, [1], [])  # u is shared by all samples
    xs_sym, us_sym = ca.MX.sym("X", NX, n_s), ca.MX.sym("u", NU)
    skip_s = ca.Function("skip_s", [xs_sym, us_sym], [xs_sym, ca.DM.zeros(NX, NX * n_s), ca.DM.zeros(NX, NU * n_s)])
    samples_step = ca.Function.conditional("samples_step", [step_s], skip_s)
    xz_sym = ca.MX.sym("z", NX)
    skip_z = ca.Function("skip_z", [xz_sym, us_sym], [xz_sym, zero_A, zero_B])
    nominal_step = ca.Function.conditional("nominal_step", [step], skip_z)

    # Initial samples x0 + sigma * w_i on the uncertain states.
    W = ca.DM(w.T)
    sel = ca.DM.zeros(NX, len(UNCERTAIN_STATES))
    for j, i in enumerate(UNCERTAIN_STATES):
        sel[i, j] = 1.0
    X = ca.repmat(x0, 1, n_s) + ca.mtimes(sel, ca.diag(sigma) @ W)
    a0 = ca.DM(A0.reshape(-1, 1))
    z = ca.mtimes(X, a0)
    Xs, As, Bs, Zs, Az, Bz = [X], [], [], [z], [], []
    for k in range(N):
        idx_s = ca.if_else(k < n_u, 0, 1)
        X, A, B = samples_step(idx_s, X, U[:, k])
        idx_z = ca.if_else(k >= n_u, 0, 1)
        zn, Ak, Bk = nominal_step(idx_z, z, U[:, k])
        z = ca.if_else(k + 1 <= n_u, ca.mtimes(X, a0), zn)
        Xs.append(X)
        As.append(A)
        Bs.append(B)
        Zs.append(z)
        Az.append(Ak)
        Bz.append(Bk)
    if not jacobians:
        return ca.Function(name, [x0, sigma, U, n_u], [ca.densify(ca.hcat(Xs)), ca.densify(ca.hcat(Zs))], ["x0", "sigma", "U", "n_u"], ["Xs", "Z"])
    outs = [ca.densify(ca.hcat(m)) for m in (Xs, As, Bs, Zs, Az, Bz)]
    return ca.Function(name, [x0, sigma, U, n_u], outs, ["x0", "sigma", "U", "n_u"], ["Xs", "As", "Bs", "Z", "Az", "Bz"])
