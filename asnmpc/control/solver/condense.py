"""The block recursion of the condensed (S)NMPC in compiled C (``condense.c``), with numpy as the fallback.

Node k+1 depends on the first 2(k+1) controls only, so each sample's sensitivity is S_{k+1} = [A_k S_k,
B_k]: 8 x 8 x 2k per sample and node, run on the samples while k < n_u and on the expected state after
that, with dE[x_k]/dU = sum_i A_0i S_ik inside the UPH. The same pass forms the gradient of the
robustified constraint (row j: sum_i W_ji S_ji inside the UPH, dh/dx(E[x_j]) dZ_j outside) and the
weighted Gauss-Newton rows of x, y, psi and v, with a fifth row per node, sqrt(mu_j) d psi_j / dU, so
that J'J holds the heading-curvature term as well (see ``condensed``). casadi's generated matrix products, measured on the same
recursion, took 2.5 times numpy's time (their sparse loops do not vectorise); this C does. It skips the
step Jacobians' structural zeros (``trajectory.chain_rows``; 27 of the 64 entries of the EDGAR model's: the
positions and the heading drive only the positions, the steering angle and the acceleration only themselves),
with the dense product's sums otherwise, term for term: 0.75-0.82 of the dense recursion's time at n_u 25-38.

Layouts (the generated linearisation's outputs, column-major): As (8, 8 n_s N) and Bs (8, 2 n_s N), node
by node and sample by sample; Az (8, 8 N), Bz (8, 2 N); W (8 n_s, N); dhz (8, N); vcoef (2, N).
sqrt_mu (N). Results, row-major: ``dZ`` (N+1, 8, 2N), ``dg`` (N, 2N), ``J`` (N, 5, 2N); row 5 of node j
is the curvature row of node j's heading (its last stays zero: mu_0 weighs node 0, fixed by x0). Columns past node k's 2k
controls stay zero. ``H`` (2N, 2N) = J'J + diag(w_u), the Gauss-Newton Hessian with the inputs' weights ``wu``
(2N): the C forms it from J's block structure (node k's rows in its first 2k+2 columns only), 0.3 of the time of
one BLAS product of the whole J here. ``qp_data`` then writes the gradient f = J' res + w_u U and the QP's
constraints straight into ``qp.SoftQp``'s buffers, with one finiteness verdict. With the line search writing only
U (``rti``), a call takes 0.85 of its time for the NMPC and 0.91-0.93 for the SNMPC at n_u 25 against the numpy
assembly and checks it replaced (the two interleaved in one process).
"""

from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np

from asnmpc.native import compiled_source
from asnmpc.control.solver.qp import INF, SoftQp
from asnmpc.vehicle.model import NU, NX

SOURCE = Path(__file__).with_name("condense.c")


class Condenser:
    """Binds the linearisation's output buffers once; ``__call__(n_u)`` fills ``dZ``, ``dg``, ``J`` and ``H``."""

    def __init__(self, N: int, n_s: int, a0: np.ndarray | None, sqrt_wy: np.ndarray, As: np.ndarray | None, Bs: np.ndarray | None,
                 Az: np.ndarray, Bz: np.ndarray, W: np.ndarray, dhz: np.ndarray, vcoef: np.ndarray, sqrt_mu: np.ndarray,
                 rows: np.ndarray, wu: np.ndarray, cache_dir: Path, flags: list[str], enabled: bool = True) -> None:
        """``rows``: the step Jacobians' structure (``trajectory.chain_rows``), which the C recursion skips the zeros of;
        ``wu``: the weights (2N) of the stacked controls, on the Hessian's diagonal."""
        self.N, self.n_s, nv = N, n_s, NU * N
        self.a0 = np.ascontiguousarray(a0 if a0 is not None else np.zeros(0), dtype=float)
        self.sqrt_wy = np.ascontiguousarray(sqrt_wy, dtype=float)
        empty = np.zeros(0)
        self._in = [As if As is not None else empty, Bs if Bs is not None else empty, Az, Bz, self.a0, W, dhz, vcoef, self.sqrt_wy, sqrt_mu]
        self.rows = np.ascontiguousarray(rows, dtype=np.int32)
        self.wu = np.ascontiguousarray(wu, dtype=float)
        self.dZ = np.zeros((N + 1, NX, nv))
        self.dg = np.zeros((N, nv))
        self.J = np.zeros((N, 5, nv))
        self.H = np.zeros((nv, nv))
        lib = compiled_source(SOURCE, cache_dir, flags, enabled)
        self.mode = "compiled" if lib is not None else "interpreted"
        if lib is not None:
            cdll = ctypes.CDLL(str(lib))
            self._fn = cdll.asnmpc_condense
            self._fn.restype = None
            self._qp_fn = cdll.asnmpc_qp_data
            self._qp_fn.restype = ctypes.c_int
            self._S = np.zeros((2, max(n_s, 1), NX, nv))  # the C recursion's work: two nodes of every sample
            self._ptrs = [ctypes.c_void_p(a.ctypes.data) for a in (*self._in, self.rows, self.wu, self._S, self.dZ, self.dg, self.J, self.H)]
            return
        # The fallback's numpy views of the inputs, and every node's sample sensitivities.
        self._Az = Az.reshape(N, NX, NX).transpose(0, 2, 1)
        self._Bz = Bz.reshape(N, NU, NX).transpose(0, 2, 1)
        if n_s:
            self._As = As.reshape(N, n_s, NX, NX).transpose(0, 1, 3, 2)
            self._Bs = Bs.reshape(N, n_s, NU, NX).transpose(0, 1, 3, 2)
            self._W = W.reshape(N, n_s, NX)
        self._dhz = dhz.reshape(N, NX)
        self._vcoef = vcoef.reshape(N, 2)
        self._sqrt_mu = sqrt_mu
        self._Ss = np.zeros((N + 1, max(n_s, 1), NX, nv))

    def bind_qp(self, U: np.ndarray, res: np.ndarray, g: np.ndarray, Z: np.ndarray, u_lb: np.ndarray, u_ub: np.ndarray,
                delta_max: float, qp: SoftQp) -> None:
        """Where ``qp_data`` reads the plan ``U`` (2N, stacked), the weighted residuals ``res`` (5N), ``g`` (N), ``Z``
        (N+1, 8) and the input bounds (2N) from, with the steering bound ``delta_max`` (rad); it writes the
        gradient ``f`` (2N) and the constraints of ``qp`` (``SoftQp.load``'s layout)."""
        self.f = np.zeros(NU * self.N)
        self._qp_in = (U, res, g, Z, u_lb, u_ub, delta_max, qp)
        if self.mode == "compiled":
            c = ctypes.c_void_p
            self._qp_ptrs = [ctypes.c_int(self.N), c(self.J.ctypes.data), c(res.ctypes.data), c(self.wu.ctypes.data), c(U.ctypes.data),
                             c(u_lb.ctypes.data), c(u_ub.ctypes.data), c(g.ctypes.data), c(Z.ctypes.data), ctypes.c_double(delta_max),
                             ctypes.c_double(INF), c(self.H.ctypes.data), c(self.dZ.ctypes.data), c(self.dg.ctypes.data), c(self.f.ctypes.data),
                             c(qp.A_hard.ctypes.data), c(qp.bu_hard.ctypes.data), c(qp.bl_hard.ctypes.data)]

    def qp_data(self) -> bool:
        """After ``__call__``: the gradient f = J' res + w_u U into ``f`` and the QP's constraints at U into the bound
        ``SoftQp``: its rows dg and d delta_f / dU of nodes 1..N, bounds 1 - g and +-delta_max - delta_f. Returns
        whether H, f and the constraints are all finite."""
        if self.mode == "compiled":
            return bool(self._qp_fn(*self._qp_ptrs))
        U, res, g, Z, u_lb, u_ub, dmax, qp = self._qp_in
        np.matmul(self.J.reshape(5 * self.N, -1).T, res, out=self.f)
        self.f += self.wu * U
        delta = Z[1:, 6]
        qp.load(u_lb - U, u_ub - U, self.dg, 1.0 - g, self.dZ[1:, 6], -dmax - delta, dmax - delta)
        return bool(np.isfinite(self.H).all() and np.isfinite(self.f).all() and np.isfinite(qp.A_hard).all()
                    and np.isfinite(qp.bu_hard).all() and np.isfinite(qp.bl_hard).all())

    def __call__(self, n_u: int) -> None:
        if self.mode == "compiled":
            self._fn(ctypes.c_int(self.N), ctypes.c_int(self.n_s), ctypes.c_int(n_u), *self._ptrs)
        else:
            self._numpy(n_u)

    def _numpy(self, n_u: int) -> None:
        """The same results as ``condense.c`` with numpy's batched products."""
        N, dZ, dg, S = self.N, self.dZ, self.dg, self._Ss
        for k in range(n_u):
            c = NU * k
            if k:
                np.matmul(self._As[k], S[k, :, :, :c], out=S[k + 1, :, :, :c])
            S[k + 1, :, :, c : c + NU] = self._Bs[k]
        k_st = max(n_u - 1, 0)  # nodes 1..n_u-1 take the gradient from the samples
        if n_u > 0:
            np.matmul(self.a0, S[1 : n_u + 1].reshape(n_u, self.n_s, -1), out=dZ[1 : n_u + 1].reshape(n_u, -1))
        if k_st > 0:
            w = self._W[:k_st].reshape(k_st, 1, -1)
            np.matmul(w, S[1 : k_st + 1].reshape(k_st, -1, S.shape[-1]), out=dg[:k_st, None, :])
        for k in range(n_u, N):
            c = NU * k
            if k:
                np.matmul(self._Az[k], dZ[k, :, :c], out=dZ[k + 1, :, :c])
            dZ[k + 1, :, c : c + NU] = self._Bz[k]
        np.matmul(self._dhz[k_st:, None, :], dZ[1 + k_st :], out=dg[k_st:, None, :])
        J, w = self.J, self.sqrt_wy
        J[:, 0:3] = dZ[1:, 0:3] * w[:, 0:3, None]
        J[:, 3] = w[:, 3, None] * (self._vcoef[:, 0, None] * dZ[1:, 3] + self._vcoef[:, 1, None] * dZ[1:, 4])
        J[:-1, 4] = self._sqrt_mu[1:, None] * dZ[1:-1, 2]
        Jm = J.reshape(5 * N, -1)
        np.matmul(Jm.T, Jm, out=self.H)
        self.H[np.diag_indices_from(self.H)] += self.wu
