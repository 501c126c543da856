"""The single-track model against analytic cases."""

import numpy as np
import pytest

from asnmpc.vehicle.model import step_function


def _simulate(vehicle, x0, u, seconds, dt=0.01):
    f = step_function(vehicle, dt)
    x = np.array(x0, float)
    xs = [x]
    for _ in range(int(round(seconds / dt))):
        x = np.array(f(x, u)).ravel()
        xs.append(x)
    return np.array(xs)


def test_straight_line_has_no_lateral_motion(vehicle):
    xs = _simulate(vehicle, [0, 0, 0, 20.0, 0, 0, 0, 0.5], [0, 0], 5.0)
    assert np.max(np.abs(xs[:, 1])) < 1e-9
    assert np.max(np.abs(xs[:, 4])) < 1e-9
    assert np.max(np.abs(xs[:, 5])) < 1e-9
    assert xs[-1, 3] > 20.0  # accelerating at 0.5 m/s^2 minus resistances


def test_speed_decays_from_drag_and_rolling_resistance(vehicle):
    v0 = 30.0
    xs = _simulate(vehicle, [0, 0, 0, v0, 0, 0, 0, 0], [0, 0], 0.5)
    F_z = vehicle.m * vehicle.g
    v_kmh = 3.6 * v0
    f_r = 0.009 + 0.002 * v_kmh / 100 + 0.0003 * (v_kmh / 100) ** 4
    decel = (0.5 * vehicle.rho * vehicle.S * vehicle.c_d * v0**2 + f_r * F_z) / vehicle.m
    measured = (v0 - xs[-1, 3]) / 0.5
    assert measured == pytest.approx(decel, rel=0.02)


def test_steady_state_circle_in_linear_range(vehicle):
    """Small steering at constant speed: yaw rate = v / R of the driven circle, and the linear
    bicycle model's psi_dot = v delta / (L + K v^2) with cornering stiffness C = B C D."""
    v, delta = 15.0, 0.02
    # Hold the speed: acceleration state that balances drag and rolling resistance.
    F_z = vehicle.m * vehicle.g
    v_kmh = 3.6 * v
    f_r = 0.009 + 0.002 * v_kmh / 100 + 0.0003 * (v_kmh / 100) ** 4
    a_hold = (0.5 * vehicle.rho * vehicle.S * vehicle.c_d * v**2 + f_r * F_z) / vehicle.m
    xs = _simulate(vehicle, [0, 0, 0, v, 0, 0, delta, a_hold], [0, 0], 30.0)
    tail = xs[-1000:]
    # Fit a circle to the last 10 s of positions (algebraic least squares).
    A = np.column_stack([2 * tail[:, 0], 2 * tail[:, 1], np.ones(len(tail))])
    b = tail[:, 0] ** 2 + tail[:, 1] ** 2
    cx, cy, c = np.linalg.lstsq(A, b, rcond=None)[0]
    R = np.sqrt(c + cx**2 + cy**2)
    speed = np.hypot(tail[:, 3], tail[:, 4]).mean()
    psi_dot = tail[:, 5].mean()
    assert psi_dot == pytest.approx(speed / R, rel=0.01)
    L = vehicle.wheelbase
    Cf = vehicle.tyre_front.B * vehicle.tyre_front.C * vehicle.tyre_front.D
    Cr = vehicle.tyre_rear.B * vehicle.tyre_rear.C * vehicle.tyre_rear.D
    K = vehicle.m / L * (vehicle.l_r / Cf - vehicle.l_f / Cr)
    assert psi_dot == pytest.approx(speed * delta / (L + K * speed**2), rel=0.03)


def test_net_acceleration_max_is_the_straight_line_acceleration_at_the_ggv_limit(vehicle):
    """At a = a_x,max(v) on a straight, dv_lon/dt of the model equals net_acceleration_max(v)."""
    import casadi as ca

    from asnmpc.vehicle.ggv import Ggv
    from asnmpc.vehicle.model import net_acceleration_max, ode

    x, u = ca.SX.sym("x", 8), ca.SX.sym("u", 2)
    f = ca.Function("f", [x, u], [ode(x, u, vehicle)])
    a_max = net_acceleration_max(vehicle)
    ggv = Ggv(vehicle.ggv)
    for v in (5.0, 11.0, 15.0, 24.0, 38.0):
        a = float(ggv.ax_max(v))
        dv = float(f([0, 0, 0, v, 0, 0, 0, a], [0, 0])[3])
        assert float(a_max(np.asarray(v))) == pytest.approx(dv, rel=1e-12)
        assert dv < a
