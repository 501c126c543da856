"""Noise: seeded and identical across controllers, sigmas in range and re-drawn, bad ranges rejected."""

import numpy as np
import pytest

from asnmpc.errors import UserError
from asnmpc.sim.disturbance import NoiseProcess, SigmaRanges

PAPER = {"xy": (0.1, 0.3), "psi": (0.008, 0.017), "v_lon": (0.5, 1.0), "v_lat": (0.5, 1.0), "psi_dot": (0.04, 0.08), "delta_f": (0.001, 0.0017)}


def test_same_seed_same_noise_and_schedule():
    a = NoiseProcess(SigmaRanges(PAPER), 5500, 0.02, 30.0, seed=7)
    b = NoiseProcess(SigmaRanges(PAPER), 5500, 0.02, 30.0, seed=7)
    c = NoiseProcess(SigmaRanges(PAPER), 5500, 0.02, 30.0, seed=8)
    assert np.array_equal(np.array([a.noise(k) for k in range(5500)]), np.array([b.noise(k) for k in range(5500)]))
    assert np.array_equal(a.sigma_schedule, b.sigma_schedule)
    assert not np.array_equal(a.sigma_schedule, c.sigma_schedule)


def test_sigmas_in_range_redrawn_every_period_and_noise_has_that_spread():
    n = NoiseProcess(SigmaRanges(PAPER), 5500, 0.02, 30.0, seed=3)
    assert n.sigma_schedule.shape[0] == 5500 // 1500 + 1
    for i, key in enumerate(("xy", "psi", "v_lon", "v_lat", "psi_dot", "delta_f")):
        lo, hi = PAPER[key]
        assert np.all((n.sigma_schedule[:, i] >= lo) & (n.sigma_schedule[:, i] <= hi))
    assert n.sigma_at(0) == n.sigma_at(1499) != n.sigma_at(1500)
    w = np.array([n.noise(k) for k in range(1500)])
    assert np.std(w[:, 3]) == pytest.approx(n.sigma_at(0)["v_lon"], rel=0.08)
    assert np.all(w[:, 7] == 0.0)  # the acceleration state is not disturbed
    assert np.array_equal(w[:, 0] != 0, w[:, 1] != 0)


@pytest.mark.parametrize("bad, msg", [({"v_lon": (-0.1, 0.5)}, "below zero"), ({"psi": (0.02, 0.01)}, "reversed"), ({"yaw": (0.0, 0.1)}, "unknown sigma")])
def test_bad_ranges(bad, msg):
    with pytest.raises(UserError, match=msg):
        SigmaRanges(bad)


def test_noise_free_means_no_range_or_every_upper_bound_zero():
    assert SigmaRanges({}).noise_free and SigmaRanges({"v_lon": (0.0, 0.0), "v_lat": (0.0, 0.0)}).noise_free
    assert not SigmaRanges({"v_lon": (0.0, 0.0), "v_lat": (0.0, 0.1)}).noise_free


def test_state_sigma_places_each_sigma_on_its_states():
    n = NoiseProcess(SigmaRanges(PAPER), 5500, 0.02, 30.0, seed=4)
    by_state = {0: "xy", 1: "xy", 2: "psi", 3: "v_lon", 4: "v_lat", 5: "psi_dot", 6: "delta_f"}
    for step in (0, 1499, 1500, 5499):
        sig = n.sigma_at(step)
        expected = [sig[by_state[i]] if i in by_state else 0.0 for i in range(8)]
        assert n.state_sigma(step).tolist() == expected
