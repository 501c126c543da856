"""The dynamic nonlinear single-track model, defined once in casadi (arXiv 2310.18753).

State x = [x_pos, y_pos, psi, v_lon, v_lat, psi_dot, delta_f, a] (m, m, rad, m/s, m/s, rad/s, rad, m/s^2),
input u = [jerk, omega_f] (m/s^3, rad/s). The same ``ode`` serves the MPC's prediction model and the
simulator's plant; each passes its own ``VehicleParams`` (model mismatch is a different params object).
"""

from __future__ import annotations

from collections.abc import Callable

import casadi as ca
import numpy as np

from asnmpc.vehicle.ggv import Ggv
from asnmpc.vehicle.params import Tyre, VehicleParams

NX = 8
NU = 2
STATE_NAMES = ("x_pos", "y_pos", "psi", "v_lon", "v_lat", "psi_dot", "delta_f", "a")
INPUT_NAMES = ("jerk", "omega_f")

_G_CLIP = 0.98
Speed = ca.SX | ca.MX | np.ndarray | float  # the resistance helpers serve the casadi model and numpy alike


def _pacejka(t: Tyre, alpha: ca.SX) -> ca.SX:
    ba = t.B * alpha
    return t.D * ca.sin(t.C * ca.atan(ba - t.E * (ba - ca.atan(ba))))


def _combined_slip_factor(F_x: ca.SX, F_z: float, C: float) -> ca.SX:
    """cos(asin(G)) = sqrt(1 - G^2), G = clip(F_x / F_max, -0.98, 0.98), F_max = sqrt(F_z^2 + (C F_z)^2)."""
    F_max = (F_z**2 + (C * F_z) ** 2) ** 0.5
    G = ca.fmin(ca.fmax(F_x / F_max, -_G_CLIP), _G_CLIP)
    return ca.sqrt(1.0 - G**2)


def rolling_coefficient(v: Speed) -> Speed:
    """Rolling-resistance coefficient f_r (-) at speed ``v`` (m/s); casadi or numpy."""
    v_100kmh = 3.6 * v / 100.0
    return 0.009 + 0.002 * v_100kmh + 0.0003 * v_100kmh**4


def drag_force(v_lon: Speed, p: VehicleParams) -> Speed:
    """Aerodynamic drag (N) at longitudinal speed ``v_lon`` (m/s); casadi or numpy."""
    return 0.5 * p.rho * p.S * p.c_d * v_lon**2


def resistance_deceleration(v: Speed, p: VehicleParams) -> Speed:
    """Deceleration (m/s^2, >= 0) from rolling resistance and drag when driving straight at ``v`` (m/s):
    what the ggv's a leaves as net acceleration is a minus this."""
    return rolling_coefficient(v) * p.g + drag_force(v, p) / p.m


def net_acceleration_max(p: VehicleParams) -> Callable[[np.ndarray], np.ndarray]:
    """v (m/s) -> the net longitudinal acceleration (m/s^2) the vehicle reaches driving straight at v: the
    ggv's accelerating limit on a minus rolling resistance and drag."""
    ggv = Ggv(p.ggv)

    def a_max(v: np.ndarray) -> np.ndarray:
        return ggv.ax_max(v) - resistance_deceleration(v, p)

    return a_max


def ode(x: ca.SX, u: ca.SX, p: VehicleParams) -> ca.SX:
    """Continuous-time dynamics x_dot = f(x, u) as a casadi expression (SX or MX)."""
    psi, v_lon, v_lat, psi_dot, delta, a = x[2], x[3], x[4], x[5], x[6], x[7]
    jerk, omega = u[0], u[1]
    v_safe = ca.fmax(v_lon, p.v_lon_guard)

    alpha_f = delta - ca.atan((v_lat + p.l_f * psi_dot) / v_safe)
    alpha_r = ca.atan((p.l_r * psi_dot - v_lat) / v_safe)

    F_zf, F_zr = p.static_axle_loads
    f_r = rolling_coefficient((v_lon**2 + v_lat**2) ** 0.5)
    F_xf = -f_r * F_zf
    F_xr = p.m * a - f_r * F_zr
    F_aero = drag_force(v_lon, p)

    F_yf = _pacejka(p.tyre_front, alpha_f) * _combined_slip_factor(F_xf, F_zf, p.tyre_front.C)
    F_yr = _pacejka(p.tyre_rear, alpha_r) * _combined_slip_factor(F_xr, F_zr, p.tyre_rear.C)

    cd, sd = ca.cos(delta), ca.sin(delta)
    return ca.vertcat(
        v_lon * ca.cos(psi) - v_lat * ca.sin(psi),
        v_lon * ca.sin(psi) + v_lat * ca.cos(psi),
        psi_dot,
        (F_xr - F_aero - F_yf * sd + F_xf * cd + p.m * v_lat * psi_dot) / p.m,
        (F_yr + F_yf * cd + F_xf * sd - p.m * v_lon * psi_dot) / p.m,
        (p.l_f * (F_yf * cd + F_xf * sd) - p.l_r * F_yr) / p.I_z,
        omega,
        jerk,
    )


def rk4_step(x: ca.SX, u: ca.SX, p: VehicleParams, dt: float, substeps: int = 1) -> ca.SX:
    """Classic RK4 over ``dt`` seconds in ``substeps`` equal steps, input held constant."""
    h = dt / substeps
    for _ in range(substeps):
        k1 = ode(x, u, p)
        k2 = ode(x + 0.5 * h * k1, u, p)
        k3 = ode(x + 0.5 * h * k2, u, p)
        k4 = ode(x + h * k3, u, p)
        x = x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def step_function(p: VehicleParams, dt: float, substeps: int = 1, name: str = "step") -> ca.Function:
    """casadi Function (x, u) -> x_next for one RK4 interval."""
    x = ca.SX.sym("x", NX)
    u = ca.SX.sym("u", NU)
    return ca.Function(name, [x, u], [rk4_step(x, u, p, dt, substeps)], ["x", "u"], ["x_next"])
