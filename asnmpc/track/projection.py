"""Projection of a position onto the race line: arc length, signed lateral deviation, local search."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from asnmpc.track.track import Track


@dataclass
class Projection:
    """Foot point on the race line: arc length ``s`` (m, in [0, L)), signed ``e_lat`` (m, left positive), on segment
    ``index`` (from point ``index`` to the next) at ``along`` (m) from its start."""

    s: float
    e_lat: float
    index: int
    along: float


class Projector:
    """Finds the closest race-line point, searching around the last one (handles the lap wrap).

    The distance is to the polyline segments, not to the vertices. A first call (or ``reset``) searches
    the whole lap.
    """

    def __init__(self, track: Track, window_back: int = 20, window_ahead: int = 80) -> None:
        self.track = track
        self._back = window_back
        self._ahead = window_ahead
        self._last: int | None = None
        n = len(track.x)
        self._n = n
        self._tx = np.roll(track.x, -1) - track.x
        self._ty = np.roll(track.y, -1) - track.y
        self._ds2 = track.ds * track.ds

    def reset(self) -> None:
        self._last = None

    def project(self, px: float, py: float) -> Projection:
        t = self.track
        lo, hi = (0, self._n) if self._last is None else (self._last - self._back, self._last + self._ahead + 1)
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
        self._last = i
        cross = float(tx[k] * dyp[k] - ty[k] * dxp[k])
        e_lat = math.copysign(math.sqrt(float(ex[k]) ** 2 + float(ey[k]) ** 2), cross) if cross else 0.0
        along = float(lam[k] * t.ds[i])
        return Projection(s=(float(t.s[i]) + along) % t.length, e_lat=e_lat, index=i, along=along)
