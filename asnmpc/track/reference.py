"""Planner emulator: the MPC's reference window along the race line from the measured position."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from asnmpc.track.projection import Projector
from asnmpc.track.track import Track, interp_periodic


@dataclass
class ReferenceWindow:
    """N+1 reference points spaced by ``dt`` seconds: x, y (m), yaw (rad, on the vehicle's branch), v (m/s), s (m)."""

    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    v: np.ndarray
    s: np.ndarray
    dt: float


class Planner:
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
                 grid_points: int = 160) -> None:
        self.track = track
        self.n_points = n_points
        self.dt = dt
        self.a_max = a_max
        self.projector = Projector(track)
        # Time of arrival along the lap at the reference speed (trapezoidal in 1/v), for s(t).
        v_next = np.roll(track.v_ref, -1)
        self._t_pts = np.concatenate([[0.0], np.cumsum(2.0 * track.ds / (track.v_ref + v_next))])
        self._s_pts = np.concatenate([track.s, [track.length]])
        self._offsets = dt * np.arange(n_points)
        # The re-timed window never reaches further than the line's top speed over the window.
        reach = 1.05 * (n_points - 1) * dt * float(np.max(track.v_ref)) + 1.0
        self._grid = np.linspace(0.0, reach, grid_points)

    def reset(self) -> None:
        self.projector.reset()

    def window(self, x_pos: float, y_pos: float, psi: float, v: float | None = None) -> ReferenceWindow:
        """Reference from the closest race-line point, re-timed from speed ``v`` (m/s) when the planner
        has ``a_max``; the yaw is shifted by 2 pi k to within pi of ``psi``."""
        t = self.track
        s0 = self.projector.project(x_pos, y_pos).s
        if self.a_max is None or v is None:
            T = self._t_pts[-1]
            tau = np.interp(s0, self._s_pts, self._t_pts) + self._offsets
            laps = np.floor(tau / T)
            s = np.interp(tau - laps * T, self._t_pts, self._s_pts) + laps * t.length
            v_ref = interp_periodic(t, t.v_ref, s)
        else:
            s, v_ref = self._retimed(s0, v)
        yaw = interp_periodic(t, t.yaw, s, t.yaw_per_lap)
        yaw += 2 * np.pi * np.round((psi - yaw[0]) / (2 * np.pi))
        return ReferenceWindow(
            x=interp_periodic(t, t.x, s),
            y=interp_periodic(t, t.y, s),
            yaw=yaw,
            v=v_ref,
            s=s,
            dt=self.dt,
        )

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
        v_plan = np.minimum(interp_periodic(self.track, self.track.v_ref, s_grid), np.sqrt(v2))
        t_grid = np.concatenate([[0.0], np.cumsum(2.0 * np.diff(d) / (v_plan[1:] + v_plan[:-1]))])
        s = np.interp(self._offsets, t_grid, s_grid)
        return s, np.interp(s, s_grid, v_plan)
