"""The solver of git 7872f1f in numpy (before the condensing moved into generated code): the oracle
that the generated solver must reproduce call by call (``test_solver_equivalence``).

Kept as it was, apart from its result type, which it shares with the package: the per-step Jacobians
come from the package's trajectory function, everything after them (the block recursion, h and the
PCE moments, the Gauss-Newton Hessian, the merit and the line search) is numpy.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from asnmpc.control.pce import Pce
from asnmpc.control.settings import MpcSettings
from asnmpc.native import compiled
from asnmpc.control.solver.rti import RtiResult
from asnmpc.control.solver.qp import SoftQp
from asnmpc.control.solver.trajectory import trajectory_function
from asnmpc.fastcall import FastCall
from asnmpc.vehicle.ggv import Ggv
from asnmpc.vehicle.model import NU, NX
from asnmpc.vehicle.params import VehicleParams


class NumpyRti:
    """(S)NMPC real-time iteration. ``stochastic=False`` gives the nominal NMPC (no samples at all).

    ``kappa``, ``n_u`` and ``sigma`` are arguments of ``step``: changing them costs nothing.
    """

    def __init__(self, vehicle: VehicleParams, settings: MpcSettings, cache_dir: Path, stochastic: bool = True) -> None:
        s = self.s = settings
        self.vehicle = vehicle
        self.ggv = Ggv(vehicle.ggv)
        g = vehicle.ggv
        brake_low = g.ax_min_high_mps2 if s.brake_at_high_limit else g.ax_min_low_mps2
        self._ax = (g.ax_max_low_mps2, g.ax_max_high_mps2, -brake_low, -g.ax_min_high_mps2)  # magnitudes (m/s^2)
        self._inv_ay2 = 1.0 / g.ay_max_mps2**2
        self.stochastic = stochastic
        N = s.N
        self.pce = Pce.build(s.n_samples, 3, s.pce_degree, s.pce_points) if stochastic else None
        n_s = s.n_samples if stochastic else 0
        w, a0 = (self.pce.w, self.pce.A[0]) if self.pce else (None, None)
        kind = "snmpc" if stochastic else "nmpc"
        t0 = time.perf_counter()
        F, self.build = compiled(trajectory_function(vehicle, s.Ts, N, w, a0, f"{kind}_jac_n{N}_s{n_s}"), cache_dir, s.cflags, s.compile)
        Fv, _ = compiled(trajectory_function(vehicle, s.Ts, N, w, a0, f"{kind}_val_n{N}_s{n_s}", jacobians=False), cache_dir, s.cflags, s.compile)
        self.build["load_s"] = time.perf_counter() - t0
        self._fc, self._fv = FastCall(F), FastCall(Fv)
        r = self._fc.res
        if stochastic:
            self._Xs = r[0].reshape(N + 1, n_s, NX)
            self._As = r[1].reshape(N, n_s, NX, NX).transpose(0, 1, 3, 2)
            self._Bs = r[2].reshape(N, n_s, NU, NX).transpose(0, 1, 3, 2)
            r = r[3:]
            self._Xs_val = self._fv.res[0].reshape(N + 1, n_s, NX)
        self._Z = r[0].reshape(N + 1, NX)
        self._Az = r[1].reshape(N, NX, NX).transpose(0, 2, 1)
        self._Bz = r[2].reshape(N, NU, NX).transpose(0, 2, 1)
        self._Z_val = self._fv.res[-1].reshape(N + 1, NX)

        nv = NU * N
        self._S = np.zeros((N + 1, n_s, NX, nv)) if stochastic else None
        self._dZ = np.zeros((N + 1, NX, nv))
        self.g = np.zeros(N)
        self.var_h = np.zeros(N)
        w_nodes = np.tile(s.weight_scale * np.asarray(s.w_y), (N, 1))
        w_nodes[-1] *= s.terminal_factor
        self._sqrt_wy = np.sqrt(w_nodes)  # (N, 4): nodes 1..N
        self._wu = np.tile(s.weight_scale * np.asarray(s.w_u), N)  # U stacked node by node: [u_0; u_1; ...]
        self._u_lb = np.tile([vehicle.jerk_min, -vehicle.omega_max], N)
        self._u_ub = np.tile([vehicle.jerk_max, vehicle.omega_max], N)
        self._diag = np.arange(nv)
        self._H = np.zeros((nv, nv))
        self._f = np.zeros(nv)
        self.dg = np.zeros((N, nv))
        self.qp = SoftQp(nv, N, N, s.slack_l1, s.slack_l2, s.qp_iter_limit, s.qp_time_limit_s)

    # ----------------------------------------------------------------- model pieces
    def _h(self, X: np.ndarray, grad: bool = False) -> tuple[np.ndarray, np.ndarray | None]:
        """h (...) from states X (..., 8) and, with ``grad``, dh/dx (..., 8) (nonzero on v_lon, psi_dot, a).

        The longitudinal limit switches with the sign of a (h is continuous there: a = 0) and, like the
        vehicle's ggv, moves linearly from its low-speed to its high-speed value between v_switch and
        v_switch_high, looked up at v_lon. With ``brake_at_high_limit`` (the authors' choice) braking is
        limited by the high-speed value at every speed.
        """
        v_lon, psi_dot, a = X[..., 3], X[..., 5], X[..., 7]
        acc_lo, acc_hi, brk_lo, brk_hi = self._ax
        p = self.ggv.p
        width = p.v_switch_high_mps - p.v_switch_mps
        t = np.clip((v_lon - p.v_switch_mps) / width, 0.0, 1.0)
        inside = (t > 0.0) & (t < 1.0)
        pos = a >= 0.0
        lo, span = np.where(pos, acc_lo, brk_lo), np.where(pos, acc_hi - acc_lo, brk_hi - brk_lo)
        ax = lo + span * t
        inv_ax2 = 1.0 / (ax * ax)
        a_lat = v_lon * psi_dot
        h = a * a * inv_ax2 + a_lat * a_lat * self._inv_ay2
        if not grad:
            return h, None
        dh = np.zeros(X.shape)
        dh[..., 3] = 2 * self._inv_ay2 * a_lat * psi_dot - 2 * a * a * inv_ax2 / ax * span * inside / width
        dh[..., 5] = 2 * self._inv_ay2 * a_lat * v_lon
        dh[..., 7] = 2 * a * inv_ax2
        return h, dh

    def _robust(self, Xs: np.ndarray | None, Z: np.ndarray, n_u: int, kappa: float, g: np.ndarray, var_h: np.ndarray,
                S: np.ndarray | None = None, dZ: np.ndarray | None = None, dg: np.ndarray | None = None) -> None:
        """Fill ``g`` (N,) = E[h] + kappa (sd[h] - sqrt(eps)) on nodes 1..N and, with sensitivities, ``dg``.

        Nodes 1..n_u-1 use the PCE of the samples (E[h] = c_0, Var[h] = sum_{k>=1} c_k^2); from n_u on
        the nominal h(E[x]) with Var = 0. The sqrt(eps) offset makes sigma = 0 give the NMPC exactly.
        With c = A h(samples), dg/dh_i = beta_i = A_0i + (kappa / sd) sum_{l>=1} c_l A_li, so the gradient
        is one weighted sum over the samples' state sensitivities: dg = sum_i beta_i dh/dx_i S_i.
        """
        eps = self.s.var_eps
        k_st = max(n_u - 1, 0)
        grad = dg is not None
        var_h[:] = 0.0
        if k_st > 0:
            h_s, dh_s = self._h(Xs[1:n_u], grad)
            A = self.pce.A
            c = A @ h_s.T  # (L, k_st)
            var = np.einsum("lk,lk->k", c[1:], c[1:])
            sd = np.sqrt(var + eps)
            g[:k_st] = c[0] + kappa * (sd - np.sqrt(eps))
            var_h[:k_st] = var
            if grad:
                beta = A[0] + (kappa / sd)[:, None] * (c[1:].T @ A[1:])  # (k_st, n_s)
                w = (beta[:, :, None] * dh_s).reshape(k_st, 1, -1)  # (k_st, 1, n_s 8)
                np.matmul(w, S[1:n_u].reshape(k_st, -1, S.shape[-1]), out=dg[:k_st, None, :])
        h_n, dh_n = self._h(Z[1 + k_st :], grad)
        g[k_st:] = h_n
        if grad:
            np.matmul(dh_n[:, None, :], dZ[1 + k_st :], out=dg[k_st:, None, :])
        skip = self.s.h_first_node - 1  # nodes before it carry no acceleration constraint
        if skip > 0:
            g[:skip] = 0.0
            var_h[:skip] = 0.0
            if grad:
                dg[:skip] = 0.0

    def _residuals(self, Z: np.ndarray, ref: tuple[np.ndarray, ...]) -> np.ndarray:
        """Weighted output residuals (N, 4) on nodes 1..N: x, y, psi, v = |(v_lon, v_lat)|."""
        ref_x, ref_y, ref_yaw, ref_v = ref
        res = np.empty((self.s.N, 4))
        res[:, 0] = Z[1:, 0] - ref_x[1:]
        res[:, 1] = Z[1:, 1] - ref_y[1:]
        res[:, 2] = Z[1:, 2] - ref_yaw[1:]
        res[:, 3] = np.hypot(Z[1:, 3], Z[1:, 4]) - ref_v[1:]
        return res * self._sqrt_wy

    def _merit(self, res: np.ndarray, U_flat: np.ndarray, g: np.ndarray) -> float:
        """Cost plus the exact penalty of the soft constraint: 0.5|r|^2 + 0.5 w_u u^2 + l1 s + 0.5 l2 s^2."""
        viol = np.maximum(g - 1.0, 0.0)
        s = self.s
        return 0.5 * float(np.sum(res**2) + np.sum(self._wu * U_flat**2)) + float(s.slack_l1 * viol.sum() + 0.5 * s.slack_l2 * np.sum(viol**2))

    # ----------------------------------------------------------------- evaluation
    def _call(self, fn: FastCall, x0: np.ndarray, U_flat: np.ndarray, n_u: int, sigma: np.ndarray) -> None:
        """Evaluate a generated trajectory function (inputs x0, sigma, U, n_u) into its bound outputs."""
        fn.args[0][:] = x0
        fn.args[1][:] = sigma if self.stochastic else 0.0
        fn.args[2][:] = U_flat
        fn.args[3][0] = n_u
        fn()

    def linearize(self, x0: np.ndarray, U_flat: np.ndarray, kappa: float, n_u: int, sigma: np.ndarray) -> None:
        """Trajectories at ``U_flat`` (controls stacked node by node) and their sensitivities.

        Fills ``Z`` (N+1, 8), ``dZ`` (N+1, 8, 2N) = dE[x_k]/dU, ``g`` (N,) the robustified constraint on
        nodes 1..N, ``dg`` (N, 2N) and ``var_h``.
        """
        N = self.s.N
        self._call(self._fc, x0, U_flat, n_u, sigma)
        dZ, S = self._dZ, self._S
        if n_u > 0:
            As, Bs = self._As, self._Bs
            for k in range(n_u):
                c = NU * k
                if k:
                    np.matmul(As[k], S[k, :, :, :c], out=S[k + 1, :, :, :c])
                S[k + 1, :, :, c : c + NU] = Bs[k]
            np.matmul(self.pce.A[0], S[: n_u + 1].reshape(n_u + 1, S.shape[1], -1), out=dZ[: n_u + 1].reshape(n_u + 1, -1))
        for k in range(n_u, N):
            c = NU * k
            if k:
                np.matmul(self._Az[k], dZ[k, :, :c], out=dZ[k + 1, :, :c])
            dZ[k + 1, :, c : c + NU] = self._Bz[k]
        self._robust(self._Xs if self.stochastic else None, self._Z, n_u, kappa, self.g, self.var_h, S, dZ, self.dg)

    def evaluate(self, x0: np.ndarray, U_flat: np.ndarray, kappa: float, n_u: int, sigma: np.ndarray) -> tuple[np.ndarray, np.ndarray | None, np.ndarray, np.ndarray]:
        """Value-only rollout: (Z, Xs, g, var_h) at ``U_flat``, without Jacobians."""
        self._call(self._fv, x0, U_flat, n_u, sigma)
        g, var_h = np.empty(self.s.N), np.empty(self.s.N)
        Xs = self._Xs_val if self.stochastic else None
        self._robust(Xs, self._Z_val, n_u, kappa, g, var_h)
        return self._Z_val, Xs, g, var_h

    @property
    def Z(self) -> np.ndarray:
        """Expected states (N+1, 8) of the last ``linearize``."""
        return self._Z

    @property
    def dZ(self) -> np.ndarray:
        """Their sensitivities (N+1, 8, 2N) to the stacked controls."""
        return self._dZ

    # ----------------------------------------------------------------- one RTI step
    def step(self, x0: np.ndarray, ref_x: np.ndarray, ref_y: np.ndarray, ref_yaw: np.ndarray, ref_v: np.ndarray,
             U: np.ndarray, kappa: float, n_u: int, sigma: np.ndarray) -> RtiResult:
        """One GN-SQP step from the plan ``U`` (2, N); the reference arrays have N+1 points (node 0 first)."""
        s, N = self.s, self.s.N
        nv = NU * N
        n_u = n_u if self.stochastic else 0
        ref = (ref_x, ref_y, ref_yaw, ref_v)
        t0 = time.perf_counter()
        U_flat = np.asarray(U, dtype=float).reshape(NU, N).ravel(order="F")
        self.linearize(x0, U_flat, kappa, n_u, sigma)
        t_lin = time.perf_counter()
        Z, dZ, g = self._Z, self._dZ, self.g

        # Cost: Gauss-Newton on nodes 1..N and the inputs.
        res = self._residuals(Z, ref)
        J = np.empty((N, 4, nv))
        J[:, 0:3] = dZ[1:, 0:3]
        v = np.hypot(Z[1:, 3], Z[1:, 4])
        J[:, 3] = (Z[1:, 3, None] * dZ[1:, 3] + Z[1:, 4, None] * dZ[1:, 4]) / v[:, None]
        J *= self._sqrt_wy[:, :, None]
        Jm = J.reshape(4 * N, nv)
        H = self._H
        np.matmul(Jm.T, Jm, out=H)
        H[self._diag, self._diag] += self._wu
        if self.s.heading_curvature:
            # The dominant neglected GN term: positions turn with the heading, p'' = -R(psi) v (dpsi)^2,
            # weighted by the residuals downstream. Only its convex part is added.
            res_p = res[:, :2] * self._sqrt_wy[:, :2]  # W (p - p_ref), nodes 1..N
            downstream = np.cumsum(res_p[::-1], axis=0)[::-1]  # sum over k >= j+1, for j = 0..N-1
            disp = Z[1:, :2] - Z[:-1, :2]
            mu = np.maximum(-np.sum(downstream * disp, axis=1), 0.0)
            Dpsi = dZ[:-1, 2]
            H += Dpsi.T @ (mu[:, None] * Dpsi)
        self._f[:] = Jm.T @ res.ravel() + self._wu * U_flat
        merit0 = self._merit(res, U_flat, g)
        t_build = time.perf_counter()

        # QP: soft robustified h on nodes 1..N, hard bound on E[delta_f], box on the inputs.
        delta = Z[1:, 6]
        dmax = self.vehicle.delta_max
        if not (np.isfinite(H).all() and np.isfinite(self._f).all() and np.isfinite(self.dg).all() and np.isfinite(g).all()):
            return self._fail(U, "nan", merit0, t0, t_lin, t_build, t_build)
        qp = self.qp.solve(H, self._f, self._u_lb - U_flat, self._u_ub - U_flat, self.dg, 1.0 - g, dZ[1:, 6], -dmax - delta, dmax - delta)
        t_qp = time.perf_counter()
        exitflag, iters = qp.exitflag, qp.iterations
        if exitflag < 0 or not np.all(np.isfinite(qp.d)):
            return self._fail(U, "qp_failure" if exitflag < 0 else "nan", merit0, t0, t_lin, t_build, t_qp, exitflag, iters)

        # Backtracking on the merit function with value-only rollouts.
        dU = qp.d
        alpha = 1.0
        for _ in range(s.line_search_steps + 1):
            U_try = U_flat + alpha * dU
            Z_try, Xs_try, g_try, var_try = self.evaluate(x0, U_try, kappa, n_u, sigma)
            merit = self._merit(self._residuals(Z_try, ref), U_try, g_try)
            if merit <= merit0 or alpha <= 2.0 ** -s.line_search_steps:
                break
            alpha *= 0.5
        t_ls = time.perf_counter()
        if not (np.isfinite(merit) and np.isfinite(Z_try).all()):
            return self._fail(U, "nan", merit0, t0, t_lin, t_build, t_qp, exitflag, iters)
        slack = np.maximum(g_try - 1.0, 0.0)
        diverged = False
        if n_u > 0:
            Xs = Xs_try[: n_u + 1]
            beta = np.abs(np.arctan2(Xs[..., 4], Xs[..., 3]))
            diverged = bool(np.any(beta > s.sideslip_max_rad) or np.any(Xs[..., 3] < s.v_lon_min_mps) or not np.isfinite(Xs).all())
        far = slack[s.infeasible_from_node - 1 :]
        status = "infeasible" if diverged or (far.size and far.max() > s.infeasible_slack_tol) else "ok"
        return RtiResult(
            U=U_try.reshape(N, NU).T.copy(), status=status, slack=slack, g=g_try, var_h=var_try, Z=Z_try.T.copy(),
            cost=merit, diverged=diverged, alpha=alpha, qp_exitflag=int(exitflag), qp_iterations=iters,
            eval_ms=(t_build - t0 + t_ls - t_qp) * 1e3, qp_ms=(t_qp - t_build) * 1e3,
            timings={"linearize_ms": (t_lin - t0) * 1e3, "build_ms": (t_build - t_lin) * 1e3, "line_search_ms": (t_ls - t_qp) * 1e3},
        )

    def _fail(self, U, status, merit0, t0, t_lin, t_build, t_qp, exitflag=0, iters=0) -> RtiResult:
        N = self.s.N
        return RtiResult(
            U=np.array(U, dtype=float).reshape(NU, N), status=status, slack=np.full(N, np.nan), g=self.g.copy(),
            var_h=self.var_h.copy(), Z=self._Z.T.copy(), cost=merit0, diverged=False, alpha=0.0, qp_exitflag=int(exitflag),
            qp_iterations=iters, eval_ms=(t_build - t0) * 1e3, qp_ms=(t_qp - t_build) * 1e3,
            timings={"linearize_ms": (t_lin - t0) * 1e3, "build_ms": (t_build - t_lin) * 1e3, "line_search_ms": 0.0},
        )
