"""The structured real-time iteration: one Gauss-Newton SQP step of the (S)NMPC per call.

The QP is condensed in the 2N controls plus N slacks on the robustified acceleration constraint.
Everything nonlinear of a step (the sample trajectories and their step Jacobians, h and its PCE
moments, the residuals, the merit) is one generated function (``condensed``); the block recursion of
the sensitivities, the Gauss-Newton rows, the Hessian J'J, the gradient and the QP's constraint rows and
bounds run in compiled C (``condense``), which writes them into the QP's buffers. The line search evaluates a
second generated function, value-only, bound to the same inputs: each trial writes only U. The verdict on the
accepted plan (finite, slacks, a diverged sample, infeasible) is one more pass of C (``verdict``).

On this tracking problem the full Gauss-Newton step is not always a contraction: where the plan lags
far behind an accelerating reference, the neglected second-order term makes the GN iteration diverge
locally (spectral radius about 1.45 measured at the start of ``monteblanco-synth``). Each step therefore
backtracks on an exact-penalty merit function, evaluated with a value-only rollout (no Jacobians), unless
``globalization`` is ``fixed-step``: then the full step is taken, as the authors' acados solver does, and the one
rollout at it gives the verdict.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from asnmpc.control.pce import Pce
from asnmpc.control.settings import MpcSettings
from asnmpc.native import compiled
from asnmpc.control.solver.condense import Condenser
from asnmpc.control.solver.condensed import input_weights, linearization_function, merit_function, sqrt_output_weights
from asnmpc.control.solver.qp import SoftQp
from asnmpc.control.solver.trajectory import batched_step, chain_rows
from asnmpc.control.solver.verdict import DIVERGED, FAR_SLACK, NOT_FINITE, Limits, Verdict
from asnmpc.fastcall import FastCall
from asnmpc.vehicle.model import NU, NX
from asnmpc.vehicle.params import VehicleParams


@dataclass
class RtiResult:
    """One RTI step: the new plan ``U`` (2, N) and what the call reports.

    ``g`` (N,) is the robustified constraint E[h] + kappa sd[h] on nodes 1..N of the new plan,
    ``slack`` (N,) its excess over 1, ``var_h`` (N,) the PCE variance of h; ``Z`` (8, N+1) the new
    plan's expected states; ``diverged``: a sample left the physical range inside the UPH; ``alpha`` the
    accepted step length; ``cost`` the merit of the new plan.
    """

    U: np.ndarray
    status: str
    slack: np.ndarray
    g: np.ndarray
    var_h: np.ndarray
    Z: np.ndarray
    cost: float
    diverged: bool
    alpha: float
    qp_exitflag: int
    qp_iterations: int
    eval_ms: float
    qp_ms: float
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def max_slack(self) -> float:
        return float(self.slack.max()) if self.slack.size else 0.0


class StructuredRti:
    """(S)NMPC real-time iteration. ``stochastic=False`` gives the nominal NMPC (no samples at all).

    ``kappa``, ``n_u`` and ``sigma`` are arguments of ``step``: changing them costs nothing.
    """

    def __init__(self, vehicle: VehicleParams, settings: MpcSettings, cache_dir: Path, stochastic: bool = True) -> None:
        s = self.s = settings
        self._halvings = s.line_search_steps if s.globalization == "line-search" else 0
        self.stochastic = stochastic
        N = s.N
        limits = Limits(s.infeasible_from_node, s.infeasible_slack_tol, s.v_lon_min_mps, float(np.tan(s.sideslip_max_rad)))
        limits.check(N)  # before anything is compiled
        self.pce = Pce.build(s.n_samples, 3, s.pce_degree, s.pce_points) if stochastic else None
        n_s = s.n_samples if stochastic else 0
        kind = "snmpc" if stochastic else "nmpc"
        t0 = time.perf_counter()
        # The samples' steps as structure-of-arrays C (``batch``), linked into each function's library.
        steps = [batched_step(vehicle, s.Ts, n_s, f"{kind}_step{'_jac' if jac else ''}_s{n_s}", jac, cache_dir, s.cflags, s.compile)
                 if stochastic else (None, []) for jac in (True, False)]
        F, self.build = compiled(linearization_function(vehicle, s, self.pce, f"{kind}_lin_n{N}_s{n_s}", steps[0][0]), cache_dir, s.cflags,
                                 s.compile, steps[0][1])
        Fv, _ = compiled(merit_function(vehicle, s, self.pce, f"{kind}_merit_n{N}_s{n_s}", steps[1][0]), cache_dir, s.cflags, s.compile,
                         steps[1][1])
        self._fc = FastCall(F)
        self._fv = FastCall(Fv, self._fc.args)  # the same inputs: the line search writes only U
        self._U_in = self._fc.args[2]
        out = dict(zip(F.name_out(), self._fc.res))
        self._Z = out["Z"].reshape(N + 1, NX)
        self.g, self.var_h = out["g"], out["var_h"]
        self._res, self._merit = out["res"], out["merit"]
        val = dict(zip(Fv.name_out(), self._fv.res))
        self._val = (val["merit"], val["g"], val["var_h"], val["Z"].reshape(N + 1, NX), val["Xs"].reshape(N + 1, n_s, NX))
        self.condense = Condenser(N, n_s, self.pce.A[0] if stochastic else None, sqrt_output_weights(s), out.get("As"), out.get("Bs"),
                                  out["Az"], out["Bz"], out["W"], out["dhz"], out["vcoef"], out["sqrt_mu"], chain_rows(vehicle, s.Ts),
                                  input_weights(s), cache_dir, s.cflags, s.compile)
        self.build["load_s"] = time.perf_counter() - t0
        self.build["condense"] = self.condense.mode
        nv = NU * N
        self._u_lb = np.tile([vehicle.jerk_min, -vehicle.omega_max], N)
        self._u_ub = np.tile([vehicle.jerk_max, vehicle.omega_max], N)
        _, g_val, _, Z_val, Xs_val = self._val
        self.verdict = Verdict(N, n_s, Z_val, g_val, Xs_val, limits, cache_dir, s.cflags, s.compile)
        self.qp = SoftQp(nv, N, N, s.slack_l1, s.slack_l2, s.qp_iter_limit, s.qp_time_limit_s)
        self.condense.bind_qp(self._U_in, self._res, self.g, self._Z, self._u_lb, self._u_ub, vehicle.delta_max, self.qp)

    # ----------------------------------------------------------------- evaluation
    def _call(self, fn: FastCall, x0: np.ndarray, U_flat: np.ndarray, kappa: float, n_u: int, sigma: np.ndarray,
              ref: tuple[np.ndarray, ...]) -> None:
        """Evaluate a generated function (inputs x0, sigma, U, n_u, kappa, ref) into its bound outputs."""
        fn.args[0][:] = x0
        fn.args[1][:] = sigma if self.stochastic else 0.0
        fn.args[2][:] = U_flat
        fn.args[3][0] = n_u
        fn.args[4][0] = kappa
        r = fn.args[5].reshape(self.s.N + 1, 4)
        for i, row in enumerate(ref):
            r[:, i] = row
        fn()

    def linearize(self, x0: np.ndarray, U_flat: np.ndarray, kappa: float, n_u: int, sigma: np.ndarray, ref: tuple[np.ndarray, ...]) -> None:
        """Trajectories at ``U_flat`` (controls stacked node by node) and their sensitivities.

        Fills ``Z`` (N+1, 8), ``dZ`` (N+1, 8, 2N) = dE[x_k]/dU, ``g`` (N,) the robustified constraint on
        nodes 1..N, ``dg`` (N, 2N), ``var_h`` and the Gauss-Newton rows ``condense.J``.
        """
        self._call(self._fc, x0, U_flat, kappa, n_u, sigma, ref)
        self.condense(n_u)

    def evaluate(self, x0: np.ndarray, U_flat: np.ndarray, kappa: float, n_u: int, sigma: np.ndarray,
                 ref: tuple[np.ndarray, ...]) -> tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Value-only rollout at ``U_flat``: (merit, g, var_h, Z, Xs), views of buffers the next call overwrites."""
        self._call(self._fv, x0, U_flat, kappa, n_u, sigma, ref)
        merit, g, var_h, Z, Xs = self._val
        return float(merit[0]), g, var_h, Z, Xs

    @property
    def Z(self) -> np.ndarray:
        """Expected states (N+1, 8) of the last ``linearize``."""
        return self._Z

    @property
    def dZ(self) -> np.ndarray:
        """Their sensitivities (N+1, 8, 2N) to the stacked controls."""
        return self.condense.dZ

    @property
    def dg(self) -> np.ndarray:
        """The gradient (N, 2N) of the robustified constraint of the last ``linearize``."""
        return self.condense.dg

    # ----------------------------------------------------------------- one RTI step
    def step(self, x0: np.ndarray, ref_x: np.ndarray, ref_y: np.ndarray, ref_yaw: np.ndarray, ref_v: np.ndarray,
             U: np.ndarray, kappa: float, n_u: int, sigma: np.ndarray) -> RtiResult:
        """One GN-SQP step from the plan ``U`` (2, N); the reference arrays have N+1 points (node 0 first)."""
        N = self.s.N
        n_u = n_u if self.stochastic else 0
        ref = (ref_x, ref_y, ref_yaw, ref_v)
        t0 = time.perf_counter()
        U_flat = np.asarray(U, dtype=float).reshape(NU, N).ravel(order="F")
        self.linearize(x0, U_flat, kappa, n_u, sigma, ref)
        t_lin = time.perf_counter()
        # Cost: Gauss-Newton on nodes 1..N (its rows include the convex heading-curvature term) and the inputs;
        # the condenser formed H = J'J + diag(w_u), the gradient and the QP's constraints: soft robustified h on
        # nodes 1..N, hard bound on E[delta_f], box on the inputs.
        finite = self.condense.qp_data()
        merit0 = float(self._merit[0])
        t_build = time.perf_counter()
        if not finite:
            return self._fail(U, "nan", merit0, t0, t_lin, t_build, t_build)
        qp = self.qp.solve_loaded(self.condense.H, self.condense.f)
        t_qp = time.perf_counter()
        exitflag, iters = qp.exitflag, qp.iterations
        if exitflag < 0 or not np.isfinite(qp.d).all():
            return self._fail(U, "qp_failure" if exitflag < 0 else "nan", merit0, t0, t_lin, t_build, t_qp, exitflag, iters)

        # Backtracking on the merit function with value-only rollouts (none with the fixed step: the full one).
        # The inputs other than U are still in place from ``linearize``.
        dU, U_try = qp.d, self._U_in
        alpha = 1.0
        merit_out, g_try, var_try, Z_try, _ = self._val
        for _ in range(self._halvings + 1):
            np.multiply(dU, alpha, out=U_try)
            U_try += U_flat
            self._fv()
            merit = float(merit_out[0])
            if merit <= merit0 or alpha <= 2.0 ** -self._halvings:
                break
            alpha *= 0.5
        t_ls = time.perf_counter()
        flags = self.verdict(merit, n_u)  # (a non-finite sample makes Z non-finite)
        if flags & NOT_FINITE:
            return self._fail(U, "nan", merit0, t0, t_lin, t_build, t_qp, exitflag, iters)
        return RtiResult(
            U=U_try.reshape(N, NU).T.copy(), status="infeasible" if flags & (DIVERGED | FAR_SLACK) else "ok", slack=self.verdict.slack.copy(),
            g=g_try.copy(), var_h=var_try.copy(), Z=Z_try.T.copy(),
            cost=merit, diverged=bool(flags & DIVERGED), alpha=alpha, qp_exitflag=int(exitflag), qp_iterations=iters,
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
