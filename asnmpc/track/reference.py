"""Planner emulator: the MPC's reference window along the race line from the measured position."""

from __future__ import annotations

import bisect
import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from asnmpc.track.projection import Projector
from asnmpc.track.track import Track


@dataclass
class ReferenceWindow:
    """N+1 reference points spaced by ``dt`` seconds: x, y (m), yaw (rad, on the vehicle's branch), v (m/s), s (m)."""

    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    v: np.ndarray
    s: np.ndarray
    dt: float

    def turns_to(self, psi: float) -> int:
        """The whole turns k that bring the first yaw to within pi of ``psi`` (rad)."""
        return round((psi - float(self.yaw[0])) / (2 * math.pi))

    def turned(self, k: int) -> ReferenceWindow:
        """The window with its yaw shifted by 2 pi ``k`` (itself for k = 0)."""
        return self if k == 0 else dataclasses.replace(self, yaw=self.yaw + 2 * math.pi * k)


def line_window(track: Track, s: np.ndarray, dt: float, v: np.ndarray | None = None) -> ReferenceWindow:
    """The race line at arc lengths ``s`` (m) with speeds ``v`` (m/s; None: the line's v_ref), its yaw unwrapped
    along the line (``Track.fields_at``)."""
    if v is None:
        x, y, yaw, v = track.fields_at(("x", "y", "yaw", "v_ref"), s)
    else:
        x, y, yaw = track.fields_at(("x", "y", "yaw"), s)
    return ReferenceWindow(x=x, y=y, yaw=yaw, v=v, s=s, dt=dt)


def window_at(track: Track, s: np.ndarray, psi: float, dt: float, v: np.ndarray | None = None) -> ReferenceWindow:
    """``line_window`` with the yaw shifted by 2 pi k to within pi of ``psi``."""
    w = line_window(track, s, dt, v)
    return w.turned(w.turns_to(psi))


class _ProjectingPlanner:
    """A planner whose only state is its ``projector``'s (the windows it keeps are those its inputs give)."""

    projector: Projector

    def reset(self) -> None:
        self.projector.reset()

    def snapshot(self) -> dict:
        return self.projector.snapshot()

    def restore(self, snap: dict) -> None:
        self.projector.restore(snap)


class ArcLengthPlanner(_ProjectingPlanner):
    """The authors' reference window: from the race-line point nearest to the vehicle, walk forward
    along the line at its reference speed until the elapsed time exceeds the horizon T_p = (n - 1) dt,
    then place the ``n_points`` evenly by arc length over that stretch.

    The points are not spaced in time: braking into a corner the window's far end lies where the car
    would be at v_ref, while the middle points sit behind the time-correct positions. The elapsed time
    sums ds_i / v_ref,i over the line's own points (rectangle rule, as a walk over the points does).

    Both ends are line points, so the window changes only when one of them does (on a line sampled every
    metre, in about a third of the 0.02 s steps): the last window is kept (read-only) and returned again
    while its ends and its yaw's turns stay.
    """

    def __init__(self, track: Track, n_points: int, dt: float, projector: Projector | None = None) -> None:
        """``projector``: how a position finds the line (default a numpy ``Projector`` of ``track``)."""
        self.track = track
        self.n_points = n_points
        self.dt = dt
        self.horizon_s = (n_points - 1) * dt
        self.projector = projector or Projector(track)
        t_pts = np.concatenate([[0.0], np.cumsum(track.ds / track.v_ref)])  # time to reach point i from point 0
        self._T = float(t_pts[-1])
        self._frac = np.linspace(0.0, 1.0, n_points)
        laps = int(np.ceil(self.horizon_s / self._T)) + 1  # the window may run over the start line, even twice
        t_ext = np.concatenate([t_pts[:-1] + k * self._T for k in range(laps + 1)])
        self._s_ext = np.concatenate([track.s + k * track.length for k in range(laps + 1)])
        # The searches of a step run on lists: bisect on Python floats, the same answers as np.searchsorted's.
        self._s_pts_list, self._t_ext_list = track.s.tolist(), t_ext.tolist()
        self._x_list, self._y_list, self._t_pts_list = track.x.tolist(), track.y.tolist(), t_pts.tolist()
        self._key: tuple[int, int] | None = None
        self._line: ReferenceWindow | None = None  # the window of the ends ``_key``, its yaw along the line
        self._last: tuple[int, ReferenceWindow] | None = None  # its last turns and the window turned by them

    def window(self, x_pos: float, y_pos: float, psi: float, v: float | None = None, s_proj: float | None = None) -> ReferenceWindow:
        """The window from the line point nearest to (x_pos, y_pos); ``v`` is not used. ``s_proj``: the arc
        length (m) of the position's projection when the caller has it already."""
        t = self.track
        n = len(t.x)
        if s_proj is None:
            s_proj = self.projector.project(x_pos, y_pos).s
        i = bisect.bisect_right(self._s_pts_list, s_proj) - 1
        j = (i + 1) % n
        xs, ys = self._x_list, self._y_list
        i0 = i if math.hypot(xs[i] - x_pos, ys[i] - y_pos) <= math.hypot(xs[j] - x_pos, ys[j] - y_pos) else i + 1
        # First point (counted on from i0, across laps) whose time from i0 exceeds T_p.
        t0 = self._t_pts_list[i0 % n] + (i0 // n) * self._T
        i_end = bisect.bisect_right(self._t_ext_list, t0 + self.horizon_s)
        if self._key != (i0, i_end):
            s_start, s_end = self._s_ext[i0], self._s_ext[i_end]
            self._line = _read_only(line_window(t, s_start + (s_end - s_start) * self._frac, self.dt))
            self._key, self._last = (i0, i_end), None
        k = self._line.turns_to(float(psi))
        if self._last is None or self._last[0] != k:
            self._last = (k, _read_only(self._line.turned(k)))
        return self._last[1]


def _read_only(w: ReferenceWindow) -> ReferenceWindow:
    """``w`` with its arrays made read-only (a window handed out again must not be changed by its users)."""
    for a in (w.x, w.y, w.yaw, w.v, w.s):
        a.flags.writeable = False
    return w


class Planner(_ProjectingPlanner):
    """Emulates a motion planner that publishes the race line ahead of the vehicle in time steps.

    Without ``a_max`` the window is the race line timed at its reference speed from the closest
    point. With ``a_max`` (the net acceleration, m/s^2, the vehicle can reach at a speed) and the
    measured speed, the planner re-times the line from the vehicle's speed like a local planner that
    replans from the current state: v(s) = min(v_ref(s), v_acc(s)), where v_acc starts at the measured
    speed and accelerates at ``a_max``. A vehicle that is slower than the line (or a line that
    accelerates faster than the vehicle can, e.g. against drag) then gets reference positions it can
    reach instead of ones that run away from it, which a tracking MPC would chase into the next
    corner too fast.
    """

    def __init__(self, track: Track, n_points: int, dt: float, a_max: Callable[[np.ndarray], np.ndarray] | None = None,
                 grid_points: int = 160, projector: Projector | None = None) -> None:
        """``projector``: how a position finds the line (default a numpy ``Projector`` of ``track``)."""
        self.track = track
        self.n_points = n_points
        self.dt = dt
        self.a_max = a_max
        self.projector = projector or Projector(track)
        self._t_pts = track.arrival_time  # for s(t)
        self._s_pts = np.concatenate([track.s, [track.length]])
        self._offsets = dt * np.arange(n_points)
        # The re-timed window never reaches further than the line's top speed over the window.
        reach = 1.05 * (n_points - 1) * dt * float(np.max(track.v_ref)) + 1.0
        self._grid = np.linspace(0.0, reach, grid_points)

    def window(self, x_pos: float, y_pos: float, psi: float, v: float | None = None, s_proj: float | None = None) -> ReferenceWindow:
        """Reference from the closest race-line point, re-timed from speed ``v`` (m/s) when the planner
        has ``a_max``; the yaw is shifted by 2 pi k to within pi of ``psi``. ``s_proj``: the arc length
        (m) of the position's projection when the caller has it already."""
        t = self.track
        s0 = self.projector.project(x_pos, y_pos).s if s_proj is None else s_proj
        if self.a_max is None or v is None:
            T = self._t_pts[-1]
            tau = np.interp(s0, self._s_pts, self._t_pts) + self._offsets
            laps = np.floor(tau / T)
            s = np.interp(tau - laps * T, self._t_pts, self._s_pts) + laps * t.length
            return window_at(t, s, psi, self.dt)
        s, v_ref = self._retimed(s0, v)
        return window_at(t, s, psi, self.dt, v_ref)

    def _retimed(self, s0: float, v0: float) -> tuple[np.ndarray, np.ndarray]:
        """Arc lengths (m) and speeds (m/s) of the window under v(s) = min(v_ref(s), v_acc(s)).

        v_acc^2 = v0^2 + 2 int a_max ds, with a_max taken at a first estimate of v_acc (a_max at v0):
        a_max falls with speed, and one such correction is enough over a 3 s window.
        """
        d = self._grid
        s_grid = s0 + d
        v0 = max(float(v0), 0.5)
        v_first = np.sqrt(v0 * v0 + 2.0 * np.maximum(self.a_max(np.asarray(v0)), 0.0) * d)
        a = np.maximum(self.a_max(v_first), 0.0)
        v2 = v0 * v0 + 2.0 * np.concatenate([[0.0], np.cumsum(0.5 * (a[1:] + a[:-1]) * np.diff(d))])
        v_plan = np.minimum(self.track.at("v_ref", s_grid), np.sqrt(v2))
        t_grid = np.concatenate([[0.0], np.cumsum(2.0 * np.diff(d) / (v_plan[1:] + v_plan[:-1]))])
        s = np.interp(self._offsets, t_grid, s_grid)
        return s, np.interp(s, s_grid, v_plan)
