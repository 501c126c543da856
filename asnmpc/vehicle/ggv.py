"""Velocity-dependent acceleration limits and the combined acceleration value h."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from asnmpc.vehicle.params import GgvParams


@dataclass(frozen=True)
class Ggv:
    """Acceleration limits by speed: ``ax_max(v)``, ``ax_min(v)`` (m/s^2, negative) and ``ay_max``; see ``GgvParams``."""

    p: GgvParams

    @property
    def ay_max(self) -> float:
        return self.p.ay_max_mps2

    def band(self, v: np.ndarray | float) -> np.ndarray:
        """Where speed ``v`` (m/s, its magnitude counts) lies between the low (0) and the high (1) limits."""
        p = self.p
        width = p.v_switch_high_mps - p.v_switch_mps
        if width <= 0:
            return (np.abs(v) >= p.v_switch_mps).astype(float)
        return np.clip((np.abs(v) - p.v_switch_mps) / width, 0.0, 1.0)

    def ax_max(self, v: np.ndarray | float) -> np.ndarray:
        return self.p.ax_max_low_mps2 + (self.p.ax_max_high_mps2 - self.p.ax_max_low_mps2) * self.band(v)

    def ax_min(self, v: np.ndarray | float) -> np.ndarray:
        return self.p.ax_min_low_mps2 + (self.p.ax_min_high_mps2 - self.p.ax_min_low_mps2) * self.band(v)

    def ax_limit(self, a: np.ndarray | float, v: np.ndarray | float) -> np.ndarray:
        """Magnitude of the longitudinal limit that applies to acceleration ``a`` at speed ``v``."""
        return np.where(np.asarray(a) >= 0.0, self.ax_max(v), -self.ax_min(v))

    def h(self, a_lon: np.ndarray | float, a_lat: np.ndarray | float, v: np.ndarray | float) -> np.ndarray:
        """Combined acceleration value h = (a_lon/a_x,lim)^2 + (a_lat/a_y,max)^2; h <= 1 is admissible."""
        return (np.asarray(a_lon) / self.ax_limit(a_lon, v)) ** 2 + (np.asarray(a_lat) / self.ay_max) ** 2
