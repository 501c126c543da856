"""The nonlinear part of one RTI step of the (S)NMPC as two generated casadi functions.

``linearization_function``: (x0, sigma, U, n_u, kappa, ref) -> the trajectories' step Jacobians, the
    expected states Z, the robustified constraint g with the weights of its gradient, the weighted
    residuals and what the Gauss-Newton rows need; ``condense`` chains the Jacobians into the condensed
    sensitivities and ``rti`` forms the QP.
``merit_function``: (x0, sigma, U, n_u, kappa, ref) -> (merit, g, var_h, Z, Xs), the value-only rollout
    of the line search.

``ref`` (4, N+1) holds x, y, yaw and v of the reference window (node 0 first); ``U`` (2, N) the controls,
column k = u_k, so its column-major data is the stacked vector [u_0; u_1; ...] of the QP.

The robustified constraint on nodes 1..n_u-1 is E[h] + kappa (sd[h] - sqrt(eps)) from the PCE of h
over the samples (E[h] = c_0, Var[h] = sum_{l>=1} c_l^2 with c = A h); its gradient is
sum_i beta_i dh/dx(x_i) S_i with beta_i = A_0i + (kappa / sd) sum_{l>=1} c_l A_li, so the function
returns W_ji = beta_i dh/dx(x_i) and ``condense`` takes the sum. From n_u on it is the nominal h(E[x]);
the sqrt(eps) offset makes sigma = 0 give the NMPC exactly.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from asnmpc.control.pce import Pce
from asnmpc.control.settings import MpcSettings
from asnmpc.control.solver.trajectory import trajectory_function
from asnmpc.vehicle.model import NU, NX
from asnmpc.vehicle.params import VehicleParams

_OPTS = {"cse": True}


def h_function(vehicle: VehicleParams, brake_at_high_limit: bool) -> ca.Function:
    """x (8) -> (h, dh/dx (8)): the combined acceleration constraint h = (a / a_x,max)^2 + (v_lon psi_dot / a_y,max)^2.

    The longitudinal limit switches with the sign of a (h is continuous there: a = 0) and, like the
    vehicle's ggv, moves linearly from its low-speed to its high-speed value between v_switch and
    v_switch_high, looked up at v_lon. With ``brake_at_high_limit`` (the authors' choice) braking is
    limited by the high-speed value at every speed. dh/dx is nonzero on v_lon, psi_dot and a.
    """
    p = vehicle.ggv
    brake_low = p.ax_min_high_mps2 if brake_at_high_limit else p.ax_min_low_mps2
    acc_lo, acc_hi, brk_lo, brk_hi = p.ax_max_low_mps2, p.ax_max_high_mps2, -brake_low, -p.ax_min_high_mps2
    inv_ay2 = 1.0 / p.ay_max_mps2**2
    width = p.v_switch_high_mps - p.v_switch_mps
    x = ca.SX.sym("x", NX)
    v_lon, psi_dot, a = x[3], x[5], x[7]
    t = ca.fmin(ca.fmax((v_lon - p.v_switch_mps) / width, 0.0), 1.0)
    inside = ca.logic_and(t > 0.0, t < 1.0)
    pos = a >= 0.0
    lo = ca.if_else(pos, acc_lo, brk_lo)
    span = ca.if_else(pos, acc_hi - acc_lo, brk_hi - brk_lo)
    ax = lo + span * t
    inv_ax2 = 1.0 / (ax * ax)
    a_lat = v_lon * psi_dot
    h = a * a * inv_ax2 + a_lat * a_lat * inv_ay2
    dh = ca.SX.zeros(NX)
    dh[3] = 2 * inv_ay2 * a_lat * psi_dot - 2 * a * a * inv_ax2 / ax * span * inside / width
    dh[5] = 2 * inv_ay2 * a_lat * v_lon
    dh[7] = 2 * a * inv_ax2
    return ca.Function("h", [x], [h, dh], _OPTS)


def sqrt_output_weights(s: MpcSettings) -> np.ndarray:
    """Square roots (N, 4) of the weights of x, y, psi and v on nodes 1..N, the terminal node's scaled."""
    w = np.tile(s.weight_scale * np.asarray(s.w_y), (s.N, 1))
    w[-1] *= s.terminal_factor
    return np.sqrt(w)


def input_weights(s: MpcSettings) -> np.ndarray:
    """Weights (2N) of the stacked controls [u_0; u_1; ...]: jerk and steering rate at every node."""
    return np.tile(s.weight_scale * np.asarray(s.w_u), s.N)


class _Problem:
    """Symbols and weights shared by the two functions."""

    def __init__(self, vehicle: VehicleParams, s: MpcSettings, pce: Pce | None) -> None:
        self.s, self.pce, self.N = s, pce, s.N
        self.n_s = pce.A.shape[1] if pce is not None else 0
        self.h = h_function(vehicle, s.brake_at_high_limit)
        self.x0, self.sigma = ca.MX.sym("x0", NX), ca.MX.sym("sigma", 3)
        self.U, self.n_u, self.kappa = ca.MX.sym("U", NU, s.N), ca.MX.sym("n_u"), ca.MX.sym("kappa")
        self.ref = ca.MX.sym("ref", 4, s.N + 1)
        self.sqrt_wy = sqrt_output_weights(s)
        self.w_u = input_weights(s)
        self.inputs = [self.x0, self.sigma, self.U, self.n_u, self.kappa, self.ref]
        self.names = ["x0", "sigma", "U", "n_u", "kappa", "ref"]

    def trajectory(self, vehicle: VehicleParams, name: str, jacobians: bool, step_s: ca.Function | None):
        pce = self.pce
        f = trajectory_function(vehicle, self.s.Ts, self.N, pce.w if pce else None, pce.A[0] if pce else None, name, jacobians, step_s)
        return f(self.x0, self.sigma, self.U, self.n_u)

    def residuals(self, Z: ca.MX) -> list[ca.MX]:
        """Weighted output residuals (4,) of nodes 1..N: x, y, psi and v = |(v_lon, v_lat)|."""
        out = []
        for j in range(1, self.N + 1):
            z, r = Z[:, j], self.ref[:, j]
            raw = ca.vertcat(z[0] - r[0], z[1] - r[1], z[2] - r[2], ca.sqrt(z[3] ** 2 + z[4] ** 2) - r[3])
            out.append(raw * self.sqrt_wy[j - 1])
        return out

    def merit(self, res: list[ca.MX], g: ca.MX) -> ca.MX:
        """Cost plus the exact penalty of the soft constraint: 0.5|r|^2 + 0.5 w_u u^2 + l1 s + 0.5 l2 s^2."""
        s = self.s
        viol = ca.fmax(g - 1.0, 0.0)
        u = ca.vec(self.U)
        return 0.5 * (ca.sumsqr(ca.vertcat(*res)) + ca.dot(self.w_u * u, u)) + s.slack_l1 * ca.sum1(viol) + 0.5 * s.slack_l2 * ca.sumsqr(viol)

    def moments(self, X: ca.MX) -> tuple[ca.MX, ca.MX, ca.MX, ca.MX, ca.MX]:
        """(g, Var[h], dh (8, n_s), c (L,), sd) of one node's samples X (8, n_s): the robustified h from the
        PCE of h over the samples."""
        h, dh = self.h.map(self.n_s)(X)  # (1, n_s), (8, n_s)
        c = ca.mtimes(ca.DM(self.pce.A), h.T)
        var = ca.sumsqr(c[1:])
        sd = ca.sqrt(var + self.s.var_eps)
        return c[0] + self.kappa * (sd - np.sqrt(self.s.var_eps)), var, dh, c, sd

    def first_node_mask(self) -> np.ndarray:
        """1 for the nodes 1..N that carry the acceleration constraint (from ``h_first_node``)."""
        mask = np.ones(self.N)
        mask[: self.s.h_first_node - 1] = 0.0
        return mask


def linearization_function(vehicle: VehicleParams, s: MpcSettings, pce: Pce | None, name: str, step_s: ca.Function | None = None) -> ca.Function:
    """Everything nonlinear of one RTI step at U (see the module docstring); ``pce`` None is the NMPC.

    Outputs: the trajectory function's step Jacobians (``As``, ``Bs`` of the samples, ``Az``, ``Bz`` of
    the expected state) and ``Z``; ``g`` (N) and ``var_h`` (N) of the robustified constraint with the
    weights of its gradient, ``W`` (8 n_s, N) = beta_i dh/dx(x_i) per sample on nodes j < n_u and
    ``dhz`` (8, N) = dh/dx(E[x_j]) on the others (zero on nodes before ``h_first_node``); the weighted
    residuals ``res`` (5, N) of x, y, psi, v and a row of zeros (the residual of J's curvature rows, see
    ``condense``) with ``vcoef`` (2, N) = (v_lon, v_lat) / v, the derivative of v; ``sqrt_mu`` (N), the
    square roots of the weights of the heading-curvature term; and the ``merit`` of U.
    """
    P = _Problem(vehicle, s, pce)
    N, n_s = P.N, P.n_s
    outs = P.trajectory(vehicle, f"{name}_traj", True, step_s)
    if n_s:
        Xs, As, Bs, Z, Az, Bz = outs
        jac = [As, Bs, Az, Bz]
    else:
        Z, Az, Bz = outs
        jac = [Az, Bz]
    mask = P.first_node_mask()
    g, var_h, W, dhz = [], [], [], []
    for j in range(1, N + 1):
        h_n, dh_n = P.h(Z[:, j])
        if n_s:
            gs, var, dh, c, sd = P.moments(Xs[:, n_s * j : n_s * (j + 1)])
            beta = ca.DM(P.pce.A[0]).T + (P.kappa / sd) * ca.mtimes(c[1:].T, ca.DM(P.pce.A[1:]))  # (1, n_s)
            on = j < P.n_u
            h_n, var = ca.if_else(on, gs, h_n), ca.if_else(on, var, 0.0)
            W.append(mask[j - 1] * ca.if_else(on, ca.vec(dh * ca.repmat(beta, NX, 1)), ca.DM.zeros(NX * n_s)))
        else:
            var = ca.MX(0)
        g.append(mask[j - 1] * h_n)
        var_h.append(mask[j - 1] * var)
        dhz.append(mask[j - 1] * dh_n)
    g = ca.vertcat(*g)
    res = P.residuals(Z)
    v = ca.sqrt(Z[3, 1:] ** 2 + Z[4, 1:] ** 2)
    vcoef = ca.vertcat(Z[3, 1:] / v, Z[4, 1:] / v)
    # The dominant neglected GN term: positions turn with the heading, p'' = -R(psi) v (dpsi)^2, weighted
    # by the residuals downstream. Only its convex part is kept: mu_j >= 0 weighs (d psi_j / dU)^2, j = 0..N-1,
    # a term of H = J'J through the rows sqrt(mu_j) d psi_j / dU of J.
    sqrt_mu, downstream = [None] * N, ca.MX.zeros(2)
    for j in range(N - 1, -1, -1):
        downstream = downstream + res[j][0:2] * P.sqrt_wy[j, 0:2]  # W (p - p_ref) of nodes j+1..N
        sqrt_mu[j] = ca.sqrt(ca.fmax(-ca.dot(downstream, Z[0:2, j + 1] - Z[0:2, j]), 0.0)) if s.heading_curvature else ca.MX(0)
    res_rows = ca.vertcat(ca.horzcat(*res), ca.MX.zeros(1, N))
    outputs = [*(ca.densify(m) for m in jac), ca.densify(Z), ca.densify(g), ca.densify(ca.vertcat(*var_h)),
               ca.densify(ca.horzcat(*W)) if n_s else ca.MX(0, N), ca.densify(ca.horzcat(*dhz)), ca.densify(res_rows),
               ca.densify(vcoef), ca.densify(ca.vertcat(*sqrt_mu)), P.merit(res, g)]
    names = (["As", "Bs"] if n_s else []) + ["Az", "Bz", "Z", "g", "var_h", "W", "dhz", "res", "vcoef", "sqrt_mu", "merit"]
    return ca.Function(name, P.inputs, outputs, P.names, names)


def merit_function(vehicle: VehicleParams, s: MpcSettings, pce: Pce | None, name: str, step_s: ca.Function | None = None) -> ca.Function:
    """The line search's value-only rollout at U: (merit, g, var_h, Z, Xs); ``Xs`` (8, n_s (N+1)) is
    empty for the NMPC. ``step_s``: the samples' value-only step (``trajectory.batched_step``)."""
    P = _Problem(vehicle, s, pce)
    N, n_s = P.N, P.n_s
    outs = P.trajectory(vehicle, f"{name}_traj", False, step_s)
    Xs, Z = outs if n_s else (ca.MX(NX, 0), outs)
    mask = P.first_node_mask()
    g, var_h = [], []
    for j in range(1, N + 1):
        h_n, _ = P.h(Z[:, j])
        if n_s:
            gs, var, *_ = P.moments(Xs[:, n_s * j : n_s * (j + 1)])
            h_n, var = ca.if_else(j < P.n_u, gs, h_n), ca.if_else(j < P.n_u, var, 0.0)
        else:
            var = ca.MX(0)
        g.append(mask[j - 1] * h_n)
        var_h.append(mask[j - 1] * var)
    g = ca.vertcat(*g)
    outputs = [P.merit(P.residuals(Z), g), ca.densify(g), ca.densify(ca.vertcat(*var_h)), ca.densify(Z), ca.densify(Xs)]
    return ca.Function(name, P.inputs, outputs, P.names, ["merit", "g", "var_h", "Z", "Xs"])
