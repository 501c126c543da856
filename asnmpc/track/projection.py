"""Projection of a position onto the race line: arc length, signed lateral deviation, local search."""

from __future__ import annotations

import ctypes
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from asnmpc.native import NativeBuild
from asnmpc.snapshot import Stateful
from asnmpc.track.track import Track


@dataclass
class Projection:
    """Foot point on the race line: arc length ``s`` (m, in [0, L)), signed ``e_lat`` (m, left positive), on segment
    ``index`` (from point ``index`` to the next) at ``along`` (m) from its start."""

    s: float
    e_lat: float
    index: int
    along: float


SOURCE = Path(__file__).with_name("projection.c")


class Projector(Stateful):
    """Finds the closest race-line point, searching around the last one (handles the lap wrap).

    The distance is to the polyline segments, not to the vertices. A first call (or ``reset``) searches
    the whole lap. With ``native`` the search runs in compiled C (``projection.c``, the numpy search's
    results bit for bit), else in numpy. Its state is the last point found.
    """

    STATE = ("_last",)

    def __init__(self, track: Track, window_back: int = 20, window_ahead: int = 80, native: NativeBuild | None = None) -> None:
        self.track = track
        self._back = window_back
        self._ahead = window_ahead
        self._last: int | None = None
        n = len(track.x)
        self._n = n
        self._tx = np.roll(track.x, -1) - track.x
        self._ty = np.roll(track.y, -1) - track.y
        self._ds2 = track.ds * track.ds
        lib = native.source(SOURCE) if native is not None else None
        self._c = None
        if lib is not None:
            fn = ctypes.CDLL(str(lib)).asnmpc_project
            fn.restype = ctypes.c_int
            fn.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_int, ctypes.c_int, ctypes.c_double, ctypes.c_double, ctypes.c_void_p]
            self._line = np.ascontiguousarray(np.concatenate([track.x, track.y, self._tx, self._ty, self._ds2]), dtype=float)
            self._out = np.zeros(4)
            self._c = (fn, self._line.ctypes.data, self._out.ctypes.data)

    @property
    def mode(self) -> str:
        return "compiled" if self._c is not None else "interpreted"

    def reset(self) -> None:
        self._last = None

    def project(self, px: float, py: float) -> Projection:
        t = self.track
        lo, hi = (0, self._n) if self._last is None else (self._last - self._back, self._last + self._ahead + 1)
        if self._c is not None:
            fn, line, out = self._c
            i = fn(line, self._n, lo, hi, px, py, out)
            lam, ex, ey, cross = self._out.tolist()
        else:
            i, lam, ex, ey, cross = self._search(lo, hi, px, py)
        self._last = i
        e_lat = math.copysign(math.sqrt(ex**2 + ey**2), cross) if cross else 0.0
        along = lam * float(t.ds[i])
        return Projection(s=(float(t.s[i]) + along) % t.length, e_lat=e_lat, index=i, along=along)

    def _search(self, lo: int, hi: int, px: float, py: float) -> tuple[int, float, float, float, float]:
        """The nearest of the segments lo .. hi - 1 (mod n) in numpy: (index, foot parameter, e_x, e_y, cross)."""
        t = self.track
        # The searched points: a slice (a view) unless the search window runs over the start line.
        idx = slice(lo, hi) if 0 <= lo and hi <= self._n else np.arange(lo, hi) % self._n
        # Segment i runs from point i to point i+1; clamp the foot parameter to [0, 1].
        dxp = px - t.x[idx]
        dyp = py - t.y[idx]
        tx, ty = self._tx[idx], self._ty[idx]
        lam = (dxp * tx + dyp * ty) / self._ds2[idx]
        np.maximum(lam, 0.0, out=lam)
        np.minimum(lam, 1.0, out=lam)
        ex = dxp - lam * tx
        ey = dyp - lam * ty
        k = int(np.argmin(ex * ex + ey * ey))
        i = lo + k if isinstance(idx, slice) else int(idx[k])
        return i, float(lam[k]), float(ex[k]), float(ey[k]), float(tx[k] * dyp[k] - ty[k] * dxp[k])
