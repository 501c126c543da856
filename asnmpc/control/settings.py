"""Settings of the NMPC / SNMPC problem (paper Problem 1; predecessor arXiv 2310.18753), SI units."""

from __future__ import annotations

from dataclasses import dataclass, field

from asnmpc.errors import check_choice

GLOBALIZATIONS = ("line-search", "fixed-step")


@dataclass
class MpcSettings:
    """Horizon, weights, soft-constraint penalties, PCE, run-time defaults and solver safeguards.

    Cost 0.5 ||y - y_ref||^2_W with y = [x_pos, y_pos, psi, v, jerk, omega_f] and
    W = weight_scale * diag(w_y + w_u); the terminal cost uses the first four weights.
    """

    Ts: float = 0.08  # s, shooting interval
    N: int = 38  # nodes: T_p = N Ts = 3.04 s
    w_y: list[float] = field(default_factory=lambda: [2.8, 2.8, 0.4, 0.2])
    w_u: list[float] = field(default_factory=lambda: [38.1, 101.4])
    weight_scale: float = 0.01
    # acados scales stage costs by T_s and leaves the terminal cost unscaled, so "the same W" at the
    # terminal node weighs 1/T_s = 12.5 times a stage in this unscaled sum.
    terminal_factor: float = 12.5
    slack_l1: float = 106.7
    slack_l2: float = 9.9
    brake_at_high_limit: bool = True  # brake against the ggv's high-speed limit at every speed (the authors': 3.5 m/s^2)
    h_first_node: int = 1  # first node that carries the (robustified) acceleration constraint
    n_samples: int = 10
    pce_points: str = "hammersley"  # the authors' set; or hammersley-midpoint (see control.pce)
    pce_degree: int = 2
    var_eps: float = 1e-6  # under the square root of Var[h]
    kappa: float = 0.42  # run-time default
    n_u: int = 25  # run-time default: T_u = 2 s
    sigma_w: list[float] = field(default_factory=lambda: [0.8, 0.35, 0.035])  # assumed std of v_lon, v_lat, psi_dot (the authors' default)
    # Slack on the robustified constraint (nodes >= infeasible_from_node) that counts as infeasible. Measured
    # under the ``paper`` noise on monteblanco (kappa 0.42, n_u 25, 5500 calls): p99 0.11, p99.9 0.19, max 0.43.
    infeasible_slack_tol: float = 0.5
    infeasible_from_node: int = 3
    sideslip_max_rad: float = 0.6  # a sample beyond this sideslip inside the UPH has diverged
    v_lon_min_mps: float = 1.0
    heading_curvature: bool = True  # add the convex second-order heading term to the GN Hessian
    # line-search: backtrack on the merit function, at most line_search_steps halvings (alpha >= 1/8);
    # fixed-step: always the full Gauss-Newton step (the authors' acados SQP-RTI, globalization FIXED_STEP).
    globalization: str = "line-search"
    line_search_steps: int = 3
    qp_iter_limit: int = 500
    qp_time_limit_s: float = 0.02
    dt_call: float = 0.02  # s between calls: the warm start shifts the plan by this much
    compile: bool = True
    # -funsafe-math-optimizations spelt out: the same code, without linking crtfastmath.o, which would
    # switch the whole process to flush-to-zero. Measured at n_u 25: the linearisation 0.41 -> 0.31 ms.
    # -march=native: this CPU's instruction set (FMA, AVX2 here: the linearisation 0.93, the recursion 0.85 of
    # their time without); the cache keys the library by the CPU's model and flags, so another CPU builds its own.
    cflags: list[str] = field(default_factory=lambda: ["-O3", "-march=native", "-fno-math-errno", "-fno-trapping-math",
                                                       "-fassociative-math", "-fno-signed-zeros", "-freciprocal-math"])

    def __post_init__(self) -> None:
        check_choice("controller.mpc.globalization", self.globalization, GLOBALIZATIONS)
