"""The verdict on the plan that the line search accepted: finite, its slacks, a diverged sample, infeasible.

One pass of compiled C (``verdict.c``) over the line search's buffers, with numpy as the fallback; the two give
the same slacks and flags, NaN included (tested on random input). In the RTI loop the numpy version's dozen
small-array calls took about 30 us a call, the C one a few.
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from asnmpc.errors import UserError
from asnmpc.native import compiled_source

SOURCE = Path(__file__).with_name("verdict.c")
NOT_FINITE, DIVERGED, FAR_SLACK = 1, 2, 4


@dataclass
class Limits:
    """What the verdict checks against: slack above ``far_tol`` from node ``first_far`` (1-based, of nodes 1..N) on
    is infeasible; a sample with v_lon below ``v_lon_min`` (m/s) or |v_lat| above ``tan_sideslip_max`` v_lon has
    diverged."""

    first_far: int
    far_tol: float
    v_lon_min: float
    tan_sideslip_max: float

    def check(self, N: int) -> None:
        """A ``UserError`` unless the first far node is one of 1..N+1 (N+1: no node counts)."""
        if not 1 <= self.first_far <= N + 1:
            raise UserError(f"controller.mpc.infeasible_from_node: expected a node in 1..{N + 1}, got {self.first_far}")


class Verdict:
    """Binds the buffers of the accepted plan: ``Z`` (N+1, 8), ``g`` (N) and ``Xs`` (N+1, n_s, 8); ``__call__``
    returns the flags and fills ``slack`` (N). ``limits`` are checked by the caller (``Limits.check``), before it
    compiles anything."""

    def __init__(self, N: int, n_s: int, Z: np.ndarray, g: np.ndarray, Xs: np.ndarray, limits: Limits, cache_dir: Path,
                 flags: list[str], enabled: bool = True) -> None:
        self.limits = limits
        self.Z, self.g, self.Xs = Z, g, Xs
        self.slack = np.zeros(N)
        lib = compiled_source(SOURCE, cache_dir, flags, enabled)
        self.mode = "compiled" if lib is not None else "interpreted"
        self._c = None
        if lib is not None:
            fn = ctypes.CDLL(str(lib)).asnmpc_verdict
            fn.restype = ctypes.c_int
            i, d, p = ctypes.c_int, ctypes.c_double, ctypes.c_void_p
            fn.argtypes = [i, i, i, i, d, d, d, d, p, p, p, p]
            self._Xs = Xs if n_s else np.zeros(1)  # (kept alive: C reads it)
            ptrs = [a.ctypes.data for a in (Z, g, self._Xs, self.slack)]
            self._c = (fn, (N, n_s), (limits.first_far, limits.far_tol, limits.v_lon_min, limits.tan_sideslip_max), ptrs)

    def __call__(self, merit: float, n_u: int) -> int:
        """The flags (``NOT_FINITE``, ``DIVERGED``, ``FAR_SLACK``) of the plan in the bound buffers with ``merit`` and
        ``n_u`` sampled nodes; ``slack`` is set unless it is not finite."""
        if self._c is not None:
            fn, dims, lim, ptrs = self._c
            return fn(*dims, n_u, *lim, merit, *ptrs)
        return self._numpy(merit, n_u)

    def _numpy(self, merit: float, n_u: int) -> int:
        lim = self.limits
        if not (np.isfinite(merit) and np.isfinite(self.Z).all()):
            return NOT_FINITE
        np.maximum(self.g - 1.0, 0.0, out=self.slack)
        flags = 0
        if n_u > 0:
            Xs = self.Xs[: n_u + 1]
            v_lon, v_lat = Xs[..., 3], Xs[..., 4]
            if not (v_lon.min() >= lim.v_lon_min and (np.abs(v_lat) <= lim.tan_sideslip_max * v_lon).all()):
                flags |= DIVERGED
        far = self.slack[lim.first_far - 1 :]
        if far.size and far.max() > lim.far_tol:
            flags |= FAR_SLACK
        return flags
