"""Random layouts: closed, within their ranges, clear of themselves, reproducible from a seed."""

import numpy as np
import pytest

from asnmpc.track.generator import LayoutRanges, random_layout
from asnmpc.track.layout import build_layout
from asnmpc.track.store import make_track


@pytest.mark.parametrize("seed", range(12))
def test_random_layouts_close_within_their_ranges(seed, ggv):
    r = LayoutRanges()
    doc = random_layout(np.random.default_rng(seed), f"r{seed}")
    segs = doc["layout"]["segments"]
    straights = [s["straight"] for s in segs if "straight" in s]
    arcs = [(s["arc"], s["angle"]) for s in segs if "arc" in s]
    assert r.corners[0] <= len(arcs) <= r.corners[1]
    assert sum(a for _, a in arcs) == pytest.approx(360.0, abs=0.01)
    assert all(r.straight_m[0] <= s <= r.straight_m[1] for s in straights)
    assert all(r.radius_m[0] <= R <= r.radius_m[1] and r.angle_deg[0] - 1e-6 <= abs(a) <= r.angle_deg[1] + 1e-6 for R, a in arcs)
    # The straights' vectors cancel the corners' chords: the exact, unsmoothed line closes.
    pos, psi = np.zeros(2), 0.0
    for s in segs:
        if "straight" in s:
            pos += s["straight"] * np.array([np.cos(psi), np.sin(psi)])
        else:
            a, k = np.deg2rad(s["angle"]), np.sign(s["angle"]) / s["arc"]
            pos += np.array([np.sin(psi + a) - np.sin(psi), np.cos(psi) - np.cos(psi + a)]) / k
            psi += a
    assert np.hypot(*pos) < 0.05
    track = make_track(doc["name"], build_layout(doc["name"], doc["layout"]), ggv, doc["v_top_mps"])
    xy = np.column_stack([track.x, track.y])
    far = np.abs(np.subtract.outer(track.s, track.s))
    far = np.minimum(far, track.length - far) > 60.0
    d = np.hypot(*(xy[:, None, :] - xy[None, :, :]).transpose(2, 0, 1))
    half = np.minimum(track.w_left, track.w_right)
    assert np.all(d[far] >= (half[:, None] + half[None, :])[far])


def test_a_seed_gives_the_same_layout():
    a, b = (random_layout(np.random.default_rng(5)) for _ in range(2))
    assert a == b and a != random_layout(np.random.default_rng(6))
