"""Built-in layouts from straights and arcs: curvature by segment, smoothed, integrated to a closed line."""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.ndimage import uniform_filter1d

from asnmpc.errors import UserError

CLOSURE_TOL_M = 2.0
CLOSURE_TOL_DEG = 0.5


def _segment(name: str, i: int, seg: Any) -> tuple[float, float]:
    """(length m, curvature 1/m) of one segment entry."""
    if not isinstance(seg, dict):
        raise UserError(f"track '{name}': segment {i} must be a mapping like {{straight: 100}} or {{arc: 20, angle: 90}}")
    if "straight" in seg:
        length = float(seg["straight"])
        if length <= 0:
            raise UserError(f"track '{name}': segment {i}: straight length must be positive")
        return length, 0.0
    if "arc" in seg:
        if "angle" not in seg:
            raise UserError(f"track '{name}': segment {i}: arc needs 'angle' (deg, positive turns left)")
        radius, angle = float(seg["arc"]), np.deg2rad(float(seg["angle"]))
        if radius <= 0:
            raise UserError(f"track '{name}': segment {i}: arc radius must be positive")
        return radius * abs(angle), float(np.sign(angle)) / radius
    raise UserError(f"track '{name}': segment {i} has neither 'straight' nor 'arc'")


def build_layout(name: str, layout: dict[str, Any]) -> dict[str, np.ndarray]:
    """Sample a segment layout into closed arrays x, y, w_left, w_right (m).

    ``layout`` keys: ``segments`` (list), ``ds_m`` (sampling, default 1), ``smoothing_m`` (length of the
    moving average on the curvature that turns corners into clothoid-like transitions, default 20),
    ``width_m`` ([left, right] default), and per segment an optional ``width``. The segments must close
    the loop (heading within 0.5 deg and position within 2 m); the small gap left by discretisation and
    smoothing is spread along the lap.
    """
    segs = layout.get("segments")
    if not isinstance(segs, list) or len(segs) < 2:
        raise UserError(f"track '{name}': layout needs a list of at least 2 'segments'")
    ds = float(layout.get("ds_m", 1.0))
    smoothing = float(layout.get("smoothing_m", 20.0))
    default_w = layout.get("width_m", [6.0, 6.0])
    lengths, curv, widths = [], [], []
    for i, seg in enumerate(segs):
        length, k = _segment(name, i, seg)
        w = seg.get("width", default_w)
        if not (isinstance(w, list) and len(w) == 2):
            raise UserError(f"track '{name}': segment {i}: width must be [left, right] in m")
        lengths.append(length)
        curv.append(k)
        widths.append([float(w[0]), float(w[1])])
    ends = np.cumsum(lengths)
    L = float(ends[-1])
    n = max(int(round(L / ds)), 8)
    h = L / n
    s_mid = (np.arange(n) + 0.5) * h
    # Cell-averaged curvature from the exact, piecewise-linear heading: the turn is kept exactly.
    heading = np.concatenate([[0.0], np.cumsum(np.asarray(curv) * np.asarray(lengths))])
    psi_edges = np.interp(np.arange(n + 1) * h, np.concatenate([[0.0], ends]), heading)
    kappa = np.diff(psi_edges) / h
    w = np.asarray(widths)[np.minimum(np.searchsorted(ends, s_mid), len(ends) - 1)]

    turn = float(np.sum(kappa) * h)
    if abs(abs(turn) - 2 * np.pi) > np.deg2rad(CLOSURE_TOL_DEG):
        raise UserError(f"track '{name}': segments turn by {np.rad2deg(turn):.2f} deg in all, expected +-360 (unclosed loop)")
    kappa = kappa * (2 * np.pi * np.sign(turn) / turn)
    gap = _integrate(kappa, h)[:, -1]
    if np.hypot(*gap) > CLOSURE_TOL_M:
        raise UserError(f"track '{name}': segments end {np.hypot(*gap):.2f} m from the start (unclosed loop, tolerance {CLOSURE_TOL_M} m)")

    window = max(int(round(smoothing / h)), 1)
    kappa_s = uniform_filter1d(kappa, size=window, mode="wrap")
    w_s = uniform_filter1d(w, size=window, axis=0, mode="wrap")
    xy = _integrate(kappa_s, h)
    frac = np.arange(n + 1) / n
    xy = xy - np.outer(xy[:, -1], frac)
    return {"x": xy[0, :-1], "y": xy[1, :-1], "w_left": w_s[:, 0], "w_right": w_s[:, 1]}


def _integrate(kappa: np.ndarray, h: float) -> np.ndarray:
    """Positions (2, n+1) of a line starting at the origin heading +x, curvature ``kappa`` per step ``h``."""
    psi = np.concatenate([[0.0], np.cumsum(kappa * h)])
    psi_mid = 0.5 * (psi[:-1] + psi[1:])
    x = np.concatenate([[0.0], np.cumsum(np.cos(psi_mid) * h)])
    y = np.concatenate([[0.0], np.cumsum(np.sin(psi_mid) * h)])
    return np.vstack([x, y])
