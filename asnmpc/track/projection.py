"""Projection of a position onto the race line: arc length, signed lateral deviation, local search."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from asnmpc.track.track import Track


@dataclass
class Projection:
    """Foot point on the race line: arc length ``s`` (m, in [0, L)), signed ``e_lat`` (m, left positive)."""

    s: float
    e_lat: float
    index: int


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
        tx, ty, ds = self._tx[idx], self._ty[idx], t.ds[idx]
        lam = np.clip((dxp * tx + dyp * ty) / (ds * ds), 0.0, 1.0)
        ex = dxp - lam * tx
        ey = dyp - lam * ty
        k = int(np.argmin(ex * ex + ey * ey))
        i = lo + k if isinstance(idx, slice) else int(idx[k])
        self._last = i
        side = np.sign(tx[k] * dyp[k] - ty[k] * dxp[k])
        e_lat = side * np.sqrt(ex[k] ** 2 + ey[k] ** 2)
        s = (t.s[i] + lam[k] * ds[k]) % t.length
        return Projection(s=float(s), e_lat=float(e_lat), index=i)
