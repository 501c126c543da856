"""Speed profile of a closed race line from a forward-backward pass under the ggv limits."""

from __future__ import annotations

import dataclasses
import functools

import numpy as np

from asnmpc.vehicle.ggv import Ggv
from asnmpc.vehicle.params import GgvParams


def _ax_available(v: np.ndarray | float, kappa: float, ax_lim: float, ay_max: float) -> float:
    """Longitudinal acceleration left on the ggv ellipse at speed v on curvature kappa (m/s^2, >= 0)."""
    ratio = min((v * v * abs(kappa)) / ay_max, 1.0)
    return ax_lim * np.sqrt(1.0 - ratio * ratio)


def speed_profile(ds: np.ndarray, kappa: np.ndarray, ggv: Ggv, v_top: float, laps: int = 3) -> np.ndarray:
    """Reference speed (m/s) at each point of a closed line.

    ``ds[i]`` is the arc length from point i to point i+1 (the last entry closes the loop), ``kappa``
    the curvature (1/m) at each point. Lateral limit: v^2 |kappa| <= a_y,max; longitudinal: the part of
    the ggv ellipse left over, accelerating forward and braking backward. Repeating the passes over
    ``laps`` laps makes the profile consistent where the lap closes.

    The pass takes about 0.1 ms a point; a process keeps the profiles of its last few lines (a study loads
    each of its tracks for every job).
    """
    ds, kappa = np.asarray(ds, float), np.asarray(kappa, float)
    return _profile(ds.tobytes(), kappa.tobytes(), dataclasses.astuple(ggv.p), float(v_top), laps).copy()


@functools.lru_cache(maxsize=16)
def _profile(ds_bytes: bytes, kappa_bytes: bytes, ggv_params: tuple, v_top: float, laps: int) -> np.ndarray:
    ds, kappa, ggv = np.frombuffer(ds_bytes), np.frombuffer(kappa_bytes), Ggv(GgvParams(*ggv_params))
    n = len(kappa)
    v_lat = np.minimum(v_top, np.sqrt(ggv.ay_max / np.maximum(np.abs(kappa), 1e-9)))
    v = v_lat.copy()
    for _ in range(laps):
        for i in range(n):  # forward: accelerate
            j = (i + 1) % n
            ax = _ax_available(v[i], kappa[i], float(ggv.ax_max(v[i])), ggv.ay_max)
            v[j] = min(v[j], np.sqrt(v[i] ** 2 + 2.0 * ax * ds[i]))
        for i in range(n - 1, -1, -1):  # backward: brake
            j = (i + 1) % n
            # a = v dv/ds belongs to point i, whose speed is the unknown: take the smaller deceleration
            # available at its upper bound v[i] and at the speed that bound allows.
            ax = _ax_available(v[i], kappa[i], float(-ggv.ax_min(v[i])), ggv.ay_max)
            v_cand = np.sqrt(v[j] ** 2 + 2.0 * ax * ds[i])
            ax = min(ax, _ax_available(v_cand, kappa[i], float(-ggv.ax_min(v_cand)), ggv.ay_max))
            v[i] = min(v[i], np.sqrt(v[j] ** 2 + 2.0 * ax * ds[i]))
    return v

