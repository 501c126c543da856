"""A closed track: race line sampled by arc length, with widths to the borders and a reference speed."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from asnmpc.errors import UserError

MIN_POINTS = 8


@dataclass
class Track:
    """Closed race line (the last point does not repeat the first) with per-point data.

    ``x, y`` (m), ``v_ref`` (m/s), ``w_left, w_right`` (m, from the race line to the left and right
    border, both positive). Derived: ``s`` arc length (m), ``yaw`` (rad, unwrapped along the lap),
    ``kappa`` (1/m) and ``a_ref`` (m/s^2).
    """

    name: str
    x: np.ndarray
    y: np.ndarray
    v_ref: np.ndarray
    w_left: np.ndarray
    w_right: np.ndarray
    description: str = ""
    source: str = ""
    s: np.ndarray = field(init=False)
    ds: np.ndarray = field(init=False)
    yaw: np.ndarray = field(init=False)
    kappa: np.ndarray = field(init=False)
    a_ref: np.ndarray = field(init=False)
    yaw_per_lap: float = field(init=False)
    _length: float = field(init=False, repr=False, compare=False)
    _closed: dict = field(init=False, default_factory=dict, repr=False, compare=False)

    def __post_init__(self) -> None:
        for k in ("x", "y", "v_ref", "w_left", "w_right"):
            setattr(self, k, np.asarray(getattr(self, k), dtype=float))
        validate_arrays(self.name, x=self.x, y=self.y, v_ref=self.v_ref, w_left=self.w_left, w_right=self.w_right)
        if np.any(self.v_ref <= 0):
            raise UserError(f"track '{self.name}': reference speed must be positive everywhere")
        dx = np.roll(self.x, -1) - self.x
        dy = np.roll(self.y, -1) - self.y
        self.ds = np.hypot(dx, dy)
        if np.any(self.ds < 1e-6):
            raise UserError(f"track '{self.name}': repeated consecutive points (zero-length segment)")
        self.s = np.concatenate([[0.0], np.cumsum(self.ds[:-1])])
        self._length = float(self.ds.sum())
        seg_yaw = np.unwrap(np.arctan2(dy, dx))
        self.yaw_per_lap = _turn(seg_yaw)
        # Point yaw: mean of the headings of the segments before and after the point.
        prev = np.concatenate([[seg_yaw[-1] - self.yaw_per_lap], seg_yaw[:-1]])
        self.yaw = 0.5 * (prev + seg_yaw)
        dyaw = np.diff(np.concatenate([self.yaw, [self.yaw[0] + self.yaw_per_lap]]))
        self.kappa = 0.5 * (dyaw + np.roll(dyaw, 1)) / (0.5 * (self.ds + np.roll(self.ds, 1)))
        self.a_ref = (np.roll(self.v_ref, -1) ** 2 - self.v_ref**2) / (2.0 * self.ds)

    def at(self, name: str, s_query: np.ndarray | float) -> np.ndarray:
        """Linear interpolation of the per-point field ``name`` (``x``, ``yaw``, ``v_ref``, ...) at arc lengths
        ``s_query`` (m, any real: it wraps per lap). The unwrapped ``yaw`` gains ``yaw_per_lap`` per lap, so
        it stays continuous across the start line."""
        return self.fields_at((name,), s_query)[0]

    def fields_at(self, names: tuple[str, ...], s_query: np.ndarray | float) -> np.ndarray:
        """``at`` of several fields at once, (len(names), *shape of s_query): the segment of each arc length
        is searched once for all of them. The values are ``np.interp``'s: slope (f_j+1 - f_j) / (s_j+1 - s_j)
        times (s - s_j), plus f_j."""
        xp, rows, offset = self._table(names)
        L, k = self.length, len(names)
        shape = np.shape(s_query)
        q = np.asarray(s_query, dtype=float).reshape(-1)
        laps = np.floor(q / L)
        s = q - laps * L
        np.maximum(s, 0.0, out=s)  # within the lap also where the division rounded
        np.minimum(s, L, out=s)
        j = xp.searchsorted(s, "right")
        j -= 1
        at_j = rows.take(j, axis=1)  # slopes, then values
        out = at_j[:k] * (s - xp.take(j)) + at_j[k:]
        if offset is not None:
            out += offset[:, None] * laps
        return out.reshape(k, *shape)

    def fields_on_segment(self, names: tuple[str, ...], i: int, d: float) -> np.ndarray:
        """``fields_at`` of the point ``d`` (m, 0 <= d <= ds[i]) along segment ``i`` (from point i to point i + 1
        of the closed line), where the caller knows the segment already (a projection's foot point): (len(names),)."""
        at_i = self._table(names)[1][:, i]  # slopes, then values
        k = len(names)
        return at_i[:k] * d + at_i[k:]

    def _table(self, names: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """``_closed_table`` of ``names``, built once and kept."""
        table = self._closed.get(names)
        if table is None:
            table = self._closed[names] = self._closed_table(names)
        return table

    def _closed_table(self, names: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """The fields ``names`` over the closed lap, one point past its end (s = L, then the first segment again),
        so that s = L finds a segment: (s (n+2), their slopes and values stacked (2k, n+2), per-lap offsets (k) or None)."""
        offset = np.array([self.yaw_per_lap if name == "yaw" else 0.0 for name in names])
        values = np.array([getattr(self, name) for name in names], dtype=float)
        fp = np.concatenate([values, values[:, :2] + offset[:, None]], axis=1)
        xp = np.concatenate([self.s, [self.length, self.length + self.ds[0]]])
        slope = np.zeros_like(fp)
        slope[:, :-1] = (fp[:, 1:] - fp[:, :-1]) / (xp[1:] - xp[:-1])
        return xp, np.concatenate([slope, fp]), offset if offset.any() else None

    @property
    def length(self) -> float:
        """Lap length in m."""
        return self._length

    @property
    def arrival_time(self) -> np.ndarray:
        """Time (s) to reach each point from point 0 at the reference speed, trapezoidal in 1/v; n + 1
        values, the last one the lap time (back at point 0)."""
        v_next = np.roll(self.v_ref, -1)
        return np.concatenate([[0.0], np.cumsum(2.0 * self.ds / (self.v_ref + v_next))])

    @property
    def lap_time(self) -> float:
        """Lap time at the reference speed in s."""
        return float(self.arrival_time[-1])

    @property
    def v_max(self) -> float:
        return float(self.v_ref.max())

    def normals(self) -> tuple[np.ndarray, np.ndarray]:
        """Unit left normals (n_x, n_y) at the points."""
        return -np.sin(self.yaw), np.cos(self.yaw)

    def borders(self) -> tuple[np.ndarray, np.ndarray]:
        """Left and right border polylines, each shape (n, 2)."""
        nx, ny = self.normals()
        left = np.column_stack([self.x + nx * self.w_left, self.y + ny * self.w_left])
        right = np.column_stack([self.x - nx * self.w_right, self.y - ny * self.w_right])
        return left, right

    def figures(self) -> dict[str, float | str]:
        """Summary figures for listings."""
        r_min = 1.0 / max(float(np.max(np.abs(self.kappa))), 1e-9)
        return {
            "name": self.name,
            "length_m": round(self.length, 1),
            "v_max_mps": round(self.v_max, 2),
            "v_min_mps": round(float(self.v_ref.min()), 2),
            "lap_time_s": round(self.lap_time, 1),
            "r_min_m": round(r_min, 1),
            "width_min_m": round(float(np.min(self.w_left + self.w_right)), 1),
            "width_max_m": round(float(np.max(self.w_left + self.w_right)), 1),
            "points": len(self.x),
        }


def _turn(seg_yaw: np.ndarray) -> float:
    """Total heading change over the closed loop, rounded to a multiple of 2 pi."""
    closing = np.angle(np.exp(1j * (seg_yaw[0] - seg_yaw[-1])))
    total = seg_yaw[-1] - seg_yaw[0] + closing
    return float(2 * np.pi * round(total / (2 * np.pi)))


def validate_arrays(name: str, **arrays: np.ndarray) -> None:
    """Check that the named per-point arrays are finite, of one length and long enough."""
    lengths = {k: len(v) for k, v in arrays.items()}
    if len(set(lengths.values())) > 1:
        detail = ", ".join(f"{k}={n}" for k, n in lengths.items())
        raise UserError(f"track '{name}': arrays of different lengths ({detail})")
    n = next(iter(lengths.values()))
    if n < MIN_POINTS:
        raise UserError(f"track '{name}': {n} points, expected at least {MIN_POINTS}")
    for k, v in arrays.items():
        if not np.all(np.isfinite(v)):
            raise UserError(f"track '{name}': '{k}' contains non-finite numbers")
    for k in ("w_left", "w_right"):
        if k in arrays and np.any(arrays[k] < 0):
            raise UserError(f"track '{name}': negative width in '{k}'")
