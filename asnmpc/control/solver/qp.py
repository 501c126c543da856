"""The condensed QP with soft constraints, solved by DAQP, slack variables only when they are needed.

    min_d,s  0.5 d'Hd + f'd + sum_i (l1 s_i + 0.5 l2 s_i^2)
    s.t.     lb <= d <= ub,   G d - s <= b,   s >= 0,   cl <= C d <= cu

Exact penalty: if the QP with the soft rows made hard (G d <= b) is feasible and each of their
multipliers is at most l1, its solution with s = 0 satisfies the soft QP's KKT conditions. That QP has
no slack variables, so DAQP's dense setup is about 2.5 times cheaper; the slack QP is solved only when
the check fails. Both warm-start their active sets from the previous call's multipliers.
"""

from __future__ import annotations

from dataclasses import dataclass

import daqp
import numpy as np

from asnmpc.snapshot import Stateful

INF = 1e30


@dataclass
class QpSolution:
    d: np.ndarray
    s: np.ndarray
    exitflag: int
    iterations: int
    with_slacks: bool


class SoftQp(Stateful):
    """Preallocated workspace for QPs of ``nv`` variables, ``n_soft`` soft and ``n_hard`` hard rows; its state is
    the warm start."""

    STATE = ("lam_hard", "lam_soft")

    def __init__(self, nv: int, n_soft: int, n_hard: int, l1: float, l2: float, iter_limit: int, time_limit_s: float) -> None:
        self.nv, self.ns, self.nh = nv, n_soft, n_hard
        self.l1, self.l2 = l1, l2
        self.opts = {"iter_limit": iter_limit, "time_limit": time_limit_s}
        m = n_soft + n_hard
        # Hard variant.
        self.A_hard = np.zeros((m, nv))
        self.bu_hard = np.zeros(nv + m)
        self.bl_hard = np.zeros(nv + m)
        # Slack variant: variables [d, s].
        self.H_soft = np.zeros((nv + n_soft, nv + n_soft))
        self.H_soft[nv:, nv:] = l2 * np.eye(n_soft)
        self.f_soft = np.zeros(nv + n_soft)
        self.f_soft[nv:] = l1
        self.A_soft = np.zeros((m, nv + n_soft))
        self.A_soft[:n_soft, nv:] = -np.eye(n_soft)
        self.bu_soft = np.zeros(nv + n_soft + m)
        self.bl_soft = np.zeros(nv + n_soft + m)
        self.bu_soft[nv : nv + n_soft] = INF
        self._no_slack = np.zeros(n_soft)
        self._no_slack.flags.writeable = False
        self.reset()

    def reset(self) -> None:
        """Forget the warm start (a new run must not depend on the last one)."""
        self.lam_hard = np.zeros(self.nv + self.ns + self.nh)
        self.lam_soft = np.zeros(self.nv + 2 * self.ns + self.nh)
        self.lam_soft[self.nv : self.nv + self.ns] = -1.0  # s >= 0 active at the lower bound

    def load(self, lb: np.ndarray, ub: np.ndarray, G: np.ndarray, b: np.ndarray, C: np.ndarray, cl: np.ndarray, cu: np.ndarray) -> None:
        """The constraints of the next ``solve_loaded`` into the buffers of the QP without slacks: ``A`` = [G; C],
        ``bu`` = [ub, b, cu] and ``bl`` = [lb, -INF, cl] (``condense.c`` writes the same layout in place)."""
        nv, ns = self.nv, self.ns
        A, bu, bl = self.A_hard, self.bu_hard, self.bl_hard
        A[:ns], A[ns:] = G, C
        bu[:nv], bl[:nv] = ub, lb
        bu[nv : nv + ns], bl[nv : nv + ns] = b, -INF
        bu[nv + ns :], bl[nv + ns :] = cu, cl

    def solve(self, H: np.ndarray, f: np.ndarray, lb: np.ndarray, ub: np.ndarray, G: np.ndarray, b: np.ndarray,
              C: np.ndarray, cl: np.ndarray, cu: np.ndarray) -> QpSolution:
        self.load(lb, ub, G, b, C, cl, cu)
        return self.solve_loaded(H, f)

    def solve_loaded(self, H: np.ndarray, f: np.ndarray) -> QpSolution:
        """Solve with the constraints in ``A_hard``, ``bu_hard`` and ``bl_hard`` (``load``)."""
        nv, ns = self.nv, self.ns
        A, bu, bl = self.A_hard, self.bu_hard, self.bl_hard
        x, _, flag, info = daqp.solve(H, f, A, bu, bl, dual_start=self.lam_hard, **self.opts)
        iters = int(info["iterations"])
        if flag >= 0 and np.isfinite(x).all():
            lam = info["lam"]
            if lam[nv : nv + ns].max() <= self.l1:
                self.lam_hard = lam
                return QpSolution(x, self._no_slack, int(flag), iters, False)
        # The soft rows need slack.
        Hs, fs, As, bus, bls = self.H_soft, self.f_soft, self.A_soft, self.bu_soft, self.bl_soft
        Hs[:nv, :nv] = H
        fs[:nv] = f
        As[:, :nv] = A
        bus[:nv], bls[:nv] = bu[:nv], bl[:nv]
        bus[nv + ns :], bls[nv + ns :] = bu[nv:], bl[nv:]
        x, _, flag, info = daqp.solve(Hs, fs, As, bus, bls, dual_start=self.lam_soft, **self.opts)
        iters += int(info["iterations"])
        x = np.asarray(x)
        if flag >= 0 and np.all(np.isfinite(info["lam"])):
            self.lam_soft = np.asarray(info["lam"])
        return QpSolution(x[:nv], x[nv:], int(flag), iters, True)
