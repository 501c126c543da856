"""The closed loop: the baseline laps every built-in track; stops are clean and recorded."""

import numpy as np
import pytest

from asnmpc.control.base import StepInfo
from asnmpc.control.baseline import PurePursuitPI
from asnmpc.sim.metrics import SUMMARY_KEYS
from asnmpc.sim.simulator import ClosedLoop, SimSettings
from asnmpc.track.library import TrackLibrary


@pytest.fixture
def lib(tmp_path):
    return TrackLibrary(tmp_path)


@pytest.mark.parametrize("name", ["monteblanco", "modena", "lvms", "circle", "oval"])
def test_baseline_completes_a_lap_on_track(lib, vehicle, ggv, name):
    track = lib.load(name, ggv)
    settings = SimSettings(duration_s=track.lap_time * 1.15, stop_at_lap=True)
    res = ClosedLoop(track, vehicle, PurePursuitPI(vehicle), settings).run()
    s = res.summary
    assert s["lap_completed"], s
    assert s["stop_reason"] == "lap"
    assert set(SUMMARY_KEYS) <= set(s)
    widths = np.minimum(track.w_left, track.w_right).min()
    assert s["max_abs_e_lat_m"] < widths
    # Lap time at the reference speed, give or take the speed loop's lag.
    assert s["lap_time_s"] == pytest.approx(track.lap_time, rel=0.06)


class _Constant:
    name = "constant"
    horizon = (39, 0.08)

    def __init__(self, u):
        self.u = np.asarray(u, float)

    def reset(self, x0):
        pass

    def step(self, x_meas, ref):
        return self.u, StepInfo()


def test_leaving_the_track_stops_the_run(lib, vehicle, ggv):
    track = lib.load("oval", ggv)
    res = ClosedLoop(track, vehicle, _Constant([0.0, 0.3]), SimSettings(duration_s=30.0)).run()
    assert res.summary["stop_reason"] == "off_track"
    assert not res.summary["lap_completed"]
    last = res.log.iloc[-1]
    assert abs(last["e_lat"]) > 5.0


def test_log_has_the_documented_columns(lib, vehicle, ggv):
    track = lib.load("circle", ggv)
    res = ClosedLoop(track, vehicle, PurePursuitPI(vehicle), SimSettings(duration_s=1.0)).run()
    for col in ("t", "x_pos", "meas_x_pos", "jerk", "omega_f", "ref_x", "ref_v", "e_lat", "e_v", "h", "status", "solve_ms"):
        assert col in res.log.columns
    assert len(res.log) == 50
    assert res.summary["stop_reason"] == "duration"


def test_nan_stops_the_run_cleanly(lib, vehicle, ggv):
    track = lib.load("oval", ggv)
    res = ClosedLoop(track, vehicle, _Constant([np.nan, 0.0]), SimSettings(duration_s=5.0)).run()
    assert res.summary["stop_reason"] == "nan"
    assert len(res.log) == 1
