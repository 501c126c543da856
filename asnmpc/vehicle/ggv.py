"""Velocity-dependent acceleration limits and the combined acceleration value h."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from asnmpc.vehicle.params import GgvParams


@dataclass(frozen=True)
class Ggv:
    """Acceleration limits by speed: ``ax_max(v)``, ``ax_min(v)`` (m/s^2, negative) and ``ay_max``."""

    p: GgvParams

    @property
    def ay_max(self) -> float:
        return self.p.ay_max_mps2

    def ax_max(self, v: np.ndarray | float) -> np.ndarray:
        return np.where(np.asarray(v) < self.p.v_switch_mps, self.p.ax_max_low_mps2, self.p.ax_max_high_mps2)

    def ax_min(self, v: np.ndarray | float) -> np.ndarray:
        return np.where(np.asarray(v) < self.p.v_switch_mps, self.p.ax_min_low_mps2, self.p.ax_min_high_mps2)

    def ax_limit(self, a: np.ndarray | float, v: np.ndarray | float) -> np.ndarray:
        """Magnitude of the longitudinal limit that applies to acceleration ``a`` at speed ``v``."""
        return np.where(np.asarray(a) >= 0.0, self.ax_max(v), -self.ax_min(v))

    def h(self, a_lon: np.ndarray | float, a_lat: np.ndarray | float, v: np.ndarray | float) -> np.ndarray:
        """Combined acceleration value h = (a_lon/a_x,lim)^2 + (a_lat/a_y,max)^2; h <= 1 is admissible."""
        return (np.asarray(a_lon) / self.ax_limit(a_lon, v)) ** 2 + (np.asarray(a_lat) / self.ay_max) ** 2
