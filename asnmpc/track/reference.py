"""Planner emulator: the MPC's reference window along the race line from the measured position."""

from __future__ import annotations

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
    """Emulates a motion planner that publishes the race line ahead of the vehicle in time steps."""

    def __init__(self, track: Track, n_points: int, dt: float) -> None:
        self.track = track
        self.n_points = n_points
        self.dt = dt
        self.projector = Projector(track)
        # Time of arrival along the lap at the reference speed (trapezoidal in 1/v), for s(t).
        v_next = np.roll(track.v_ref, -1)
        self._t_pts = np.concatenate([[0.0], np.cumsum(2.0 * track.ds / (track.v_ref + v_next))])
        self._s_pts = np.concatenate([track.s, [track.length]])
        self._offsets = dt * np.arange(n_points)

    def reset(self) -> None:
        self.projector.reset()

    def window(self, x_pos: float, y_pos: float, psi: float) -> ReferenceWindow:
        """Reference from the closest race-line point; the yaw is shifted by 2 pi k to within pi of ``psi``."""
        t = self.track
        s0 = self.projector.project(x_pos, y_pos).s
        T = self._t_pts[-1]
        tau = np.interp(s0, self._s_pts, self._t_pts) + self._offsets
        laps = np.floor(tau / T)
        s = np.interp(tau - laps * T, self._t_pts, self._s_pts) + laps * t.length
        yaw = interp_periodic(t, t.yaw, s, t.yaw_per_lap)
        yaw += 2 * np.pi * np.round((psi - yaw[0]) / (2 * np.pi))
        return ReferenceWindow(
            x=interp_periodic(t, t.x, s),
            y=interp_periodic(t, t.y, s),
            yaw=yaw,
            v=interp_periodic(t, t.v_ref, s),
            s=s,
            dt=self.dt,
        )
