"""NMPC and SNMPC controllers: warm-started real-time iterations with run-time kappa, n_u (the UPH in nodes) and sigma_w."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from asnmpc.control.base import StepInfo
from asnmpc.control.settings import MpcSettings
from asnmpc.control.solver.rti import RtiResult, StructuredRti
from asnmpc.errors import UserError
from asnmpc.snapshot import Stateful
from asnmpc.track.reference import ReferenceWindow
from asnmpc.vehicle.params import VehicleParams


def shift_plan(U: np.ndarray, fraction: float) -> np.ndarray:
    """The plan (2, N) moved ``fraction`` of a shooting interval ahead (linear blend of neighbours)."""
    nxt = np.concatenate([U[:, 1:], U[:, -1:]], axis=1)
    return (1.0 - fraction) * U + fraction * nxt


class Mpc(Stateful):
    """The (S)NMPC as a controller. ``stochastic=False`` is the nominal NMPC.

    Each call shifts the previous plan by ``dt_call``, takes one RTI step from it and applies the first
    control. On any status other than ``ok`` it applies the shifted previous plan instead and marks
    the step; the next call starts again from that plan, so a failure does not poison later solves.
    The first call of a run iterates ``first_iterations`` times to start from a converged plan. Its state
    (``snapshot``): the plan, the last result, the run-time parameters and the QP's warm start.
    """

    STATE = ("U", "_has_plan", "last", "kappa", "n_u", "sigma_w")

    def __init__(self, vehicle: VehicleParams, settings: MpcSettings, cache_dir: Path, stochastic: bool = True, first_iterations: int = 10) -> None:
        self.s = settings
        self.stochastic = stochastic
        self.name = "snmpc" if stochastic else "nmpc"
        self.horizon = (settings.N + 1, settings.Ts)
        self.first_iterations = first_iterations
        self.kappa = 0.0
        self.n_u = 0
        self.sigma_w = np.zeros(3)
        self.set_params(settings.kappa, settings.n_u, settings.sigma_w)  # bad values fail before the solver is built (compiled)
        self.rti = StructuredRti(vehicle, settings, cache_dir, stochastic)
        self.U = np.zeros((2, settings.N))
        self._has_plan = False
        self.last: RtiResult | None = None

    def set_params(self, kappa: float | None = None, n_u: int | None = None, sigma_w: np.ndarray | list[float] | None = None) -> None:
        """Change the run-time parameters: kappa, the UPH ``n_u`` (nodes; T_u = n_u T_s) and the assumed
        standard deviations ``sigma_w`` of (v_lon, v_lat, psi_dot); nothing is rebuilt. Bad values are a ``UserError``."""
        if kappa is not None:
            if not np.isfinite(kappa) or kappa < 0:
                raise UserError(f"kappa: expected a finite value >= 0, got {kappa}")
            self.kappa = float(kappa)
        if n_u is not None:
            if int(n_u) != n_u or not 0 <= n_u <= self.s.N:
                raise UserError(f"n_u: expected an integer number of nodes in [0, {self.s.N}], got {n_u}")
            self.n_u = int(n_u)
        if sigma_w is not None:
            sig = np.asarray(sigma_w, dtype=float)
            if sig.shape != (3,) or not np.all(np.isfinite(sig)) or np.any(sig < 0):
                raise UserError(f"sigma_w: expected 3 finite values >= 0 (v_lon, v_lat, psi_dot), got {[float(v) for v in np.ravel(sig)]}")
            self.sigma_w = sig

    def snapshot(self) -> dict:
        return {**super().snapshot(), "qp": self.rti.qp.snapshot()}

    def restore(self, snap: dict) -> None:
        super().restore(snap)
        self.rti.qp.restore(snap["qp"])

    def reset(self, x0: np.ndarray) -> None:
        self.rti.qp.reset()
        self.U = np.zeros((2, self.s.N))
        self._has_plan = False
        self.last = None

    def solve(self, x: np.ndarray, ref: ReferenceWindow, U: np.ndarray) -> RtiResult:
        return self.rti.step(x, ref.x, ref.y, ref.yaw, ref.v, U, self.kappa, self.n_u, self.sigma_w)

    def step(self, x_meas: np.ndarray, ref: ReferenceWindow) -> tuple[np.ndarray, StepInfo]:
        t0 = time.perf_counter()
        if not self._has_plan:
            U = self.U
            for _ in range(self.first_iterations - 1):
                r = self.solve(x_meas, ref, U)
                U = r.U if r.status != "nan" and r.status != "qp_failure" else U
            self.U, self._has_plan = U, True
        warm = shift_plan(self.U, self.s.dt_call / self.s.Ts) if self.last is not None else self.U
        r = self.solve(x_meas, ref, warm)
        self.last = r
        fallback = r.status != "ok"
        self.U = warm if fallback else r.U
        u = self.U[:, 0].copy()
        info = StepInfo(
            status=r.status,
            solve_ms=(time.perf_counter() - t0) * 1e3,
            values={
                "kappa": self.kappa,
                "n_u": float(self.n_u),
                "max_slack": r.max_slack,
                "g_max": float(r.g.max()) if r.g.size else 0.0,
                "alpha": r.alpha,
                "cost": r.cost,
                "eval_ms": r.eval_ms,
                "qp_ms": r.qp_ms,
                "fallback": float(fallback),
            },
        )
        return u, info
