"""A simple, honest baseline: pure pursuit on steering and a PI loop on speed, within the input limits."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from asnmpc.control.base import StepInfo
from asnmpc.snapshot import Stateful
from asnmpc.track.reference import ReferenceWindow
from asnmpc.vehicle.ggv import Ggv
from asnmpc.vehicle.params import VehicleParams


@dataclass
class PurePursuitGains:
    """Look-ahead time and distance floor (s, m), steering-rate gain (1/s), speed PI gains, jerk gain (1/s)."""

    lookahead_s: float = 0.9
    lookahead_min_m: float = 8.0
    k_delta: float = 6.0
    k_p: float = 0.8
    k_i: float = 0.1
    k_jerk: float = 4.0
    speed_preview_s: float = 0.8


class PurePursuitPI(Stateful):
    """Steering: pure pursuit on the reference point one look-ahead ahead, rate-limited to omega_max.

    Speed: PI on the reference speed ``speed_preview_s`` ahead, demanded acceleration clipped to the
    ggv, tracked by a jerk command clipped to [jerk_min, jerk_max].
    """

    name = "baseline"
    STATE = ("_int",)  # the speed loop's integrator

    def __init__(self, vehicle: VehicleParams, gains: PurePursuitGains | None = None, horizon: tuple[int, float] = (39, 0.08), dt: float = 0.02) -> None:
        """``dt``: seconds between two calls (the integrator step)."""
        self.dt = dt
        self.p = vehicle
        self.g = gains or PurePursuitGains()
        self.ggv = Ggv(vehicle.ggv)
        self.horizon = horizon
        self._int = 0.0

    def reset(self, x0: np.ndarray) -> None:
        self._int = 0.0

    def step(self, x_meas: np.ndarray, ref: ReferenceWindow) -> tuple[np.ndarray, StepInfo]:
        t0 = time.perf_counter()
        px, py, psi, v_lon, _, _, delta, a = x_meas
        v = max(v_lon, 1.0)
        # Look-ahead point: first reference point beyond the look-ahead distance.
        ld = max(self.g.lookahead_min_m, self.g.lookahead_s * v)
        dx, dy = ref.x - px, ref.y - py
        dist = np.hypot(dx, dy)
        k = int(np.argmax(dist >= ld)) if np.any(dist >= ld) else len(dist) - 1
        c, s = np.cos(psi), np.sin(psi)
        y_l = -s * dx[k] + c * dy[k]
        curvature = 2.0 * y_l / max(dist[k] ** 2, 1e-6)
        delta_des = np.clip(np.arctan(self.p.wheelbase * curvature), -self.p.delta_max, self.p.delta_max)
        omega = np.clip(self.g.k_delta * (delta_des - delta), -self.p.omega_max, self.p.omega_max)

        kv = min(int(round(self.g.speed_preview_s / ref.dt)), len(ref.v) - 1)
        e_v = ref.v[kv] - v_lon
        self._int = np.clip(self._int + e_v * self.dt, -5.0, 5.0)
        a_des = self.g.k_p * e_v + self.g.k_i * self._int
        a_des = float(np.clip(a_des, self.ggv.ax_min(v_lon), self.ggv.ax_max(v_lon)))
        jerk = np.clip(self.g.k_jerk * (a_des - a), self.p.jerk_min, self.p.jerk_max)
        return np.array([jerk, omega]), StepInfo(status="ok", solve_ms=(time.perf_counter() - t0) * 1e3)
