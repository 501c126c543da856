"""Random closed layouts of straights and arcs within the built-in tracks' ranges, for training an agent
beyond one track and for testing generalisation (held-out real circuits stay out of training).

A layout alternates straights and corners. The corners' signed angles add up to one left-hand turn
(360 deg), some of them turning right (S-bends). With the headings fixed, the loop closes when the
straights' vectors cancel the corners' chords: a linear equation in the straight lengths, solved for
two straights of independent directions after the others are drawn. A draw whose solved lengths fall
outside the range, or whose line comes too close to itself, is drawn again.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from asnmpc.errors import UserError
from asnmpc.track.layout import build_layout


@dataclass(frozen=True)
class LayoutRanges:
    """Ranges of a random layout (m, deg, m/s), spanning monteblanco, modena and lvms: 7-10 corners of
    radius 15-73 m turning 30-180 deg, straights of 65-770 m, half-widths 3.5-7.5 m, top speed 28-37.5 m/s."""

    corners: tuple[int, int] = (7, 10)
    radius_m: tuple[float, float] = (15.0, 73.0)
    angle_deg: tuple[float, float] = (30.0, 180.0)
    straight_m: tuple[float, float] = (65.0, 770.0)
    half_width_m: tuple[float, float] = (3.5, 7.5)
    v_top_mps: tuple[float, float] = (28.0, 37.5)
    right_turn_share: float = 0.3
    clearance_m: float = 10.0  # between non-neighbouring stretches, beyond both half-widths


def _chord(radius: float, angle: float, psi: float) -> np.ndarray:
    """Displacement (m) over an arc of ``radius`` turning by ``angle`` (rad, signed) from heading ``psi``."""
    k = np.sign(angle) / radius
    return np.array([np.sin(psi + angle) - np.sin(psi), np.cos(psi) - np.cos(psi + angle)]) / k


def _angles(rng: np.random.Generator, n: int, r: LayoutRanges) -> np.ndarray | None:
    """Signed corner angles (deg) adding up to +360, or None when the draw does not fit the range."""
    lo, hi = r.angle_deg
    right = rng.random(n) < r.right_turn_share
    right[0] = False
    mags = rng.uniform(lo, hi, n)
    mags[right] = rng.uniform(lo, min(hi, 90.0), right.sum())
    left_sum = 360.0 + mags[right].sum()
    mags[~right] *= left_sum / mags[~right].sum()
    if np.any(mags < lo) or np.any(mags > hi):
        return None
    return np.where(right, -mags, mags)


def _too_close(xy: np.ndarray, half_width: np.ndarray, ds: float, clearance: float) -> bool:
    """Whether two points of the closed line that are more than a corner apart come within their
    half-widths plus ``clearance`` of each other."""
    n = len(xy)
    reach = 2 * float(half_width.max()) + clearance
    for i, j in cKDTree(xy).query_pairs(reach):
        gap = abs(i - j)
        if min(gap, n - gap) * ds > 3 * reach and np.hypot(*(xy[i] - xy[j])) < half_width[i] + half_width[j] + clearance:
            return True
    return False


def random_layout(rng: np.random.Generator, name: str = "random", ranges: LayoutRanges | None = None, attempts: int = 2000) -> dict[str, Any]:
    """A closed random layout as a project track mapping (``name``, ``description``, ``v_top_mps``, ``layout``)."""
    r = ranges or LayoutRanges()
    s_lo, s_hi = r.straight_m
    for _ in range(attempts):
        n = int(rng.integers(r.corners[0], r.corners[1] + 1))
        angles = _angles(rng, n, r)
        if angles is None:
            continue
        radii = np.exp(rng.uniform(*np.log(r.radius_m), n))
        psi = np.concatenate([[0.0], np.cumsum(np.deg2rad(angles))])[:-1]  # heading of straight i (before corner i)
        dirs = np.column_stack([np.cos(psi), np.sin(psi)])
        chords = sum(_chord(radii[i], np.deg2rad(angles[i]), psi[i]) for i in range(n))
        lengths = rng.uniform(s_lo, min(s_hi, 200.0), n)
        a, b = sorted(rng.choice(n, 2, replace=False))
        if abs(dirs[a, 0] * dirs[b, 1] - dirs[a, 1] * dirs[b, 0]) < 0.5:  # the two directions must be independent
            continue
        rest = chords + sum(lengths[i] * dirs[i] for i in range(n) if i not in (a, b))
        lengths[[a, b]] = np.linalg.solve(np.column_stack([dirs[a], dirs[b]]), -rest)
        if np.any(lengths < s_lo) or np.any(lengths > s_hi):
            continue
        half = rng.uniform(*r.half_width_m, 2 * n)
        segments = []
        for i in range(n):
            segments.append({"straight": round(float(lengths[i]), 3), "width": [round(float(half[2 * i]), 2)] * 2})
            segments.append({"arc": round(float(radii[i]), 3), "angle": round(float(angles[i]), 3), "width": [round(float(half[2 * i + 1]), 2)] * 2})
        layout = {"ds_m": 1.0, "smoothing_m": 20.0, "segments": segments}
        try:
            arrays = build_layout(name, layout)
        except UserError:
            continue
        xy = np.column_stack([arrays["x"], arrays["y"]])
        if _too_close(xy, np.minimum(arrays["w_left"], arrays["w_right"]), 1.0, r.clearance_m):
            continue
        v_top = round(float(rng.uniform(*r.v_top_mps)), 2)
        return {"name": name, "description": f"Random layout: {n} corners, {sum(lengths) + sum(radii * np.deg2rad(np.abs(angles))):.0f} m",
                "v_top_mps": v_top, "layout": layout}
    raise UserError(f"random layout: no closed layout within the ranges after {attempts} draws")
