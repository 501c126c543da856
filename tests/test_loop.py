"""The parts of the closed loop around the controller: actuation, estimate, reference window, noise path."""

import numpy as np
import pytest

from asnmpc.control.base import StepInfo
from asnmpc.experiments.config import compose_config
from asnmpc.sim.disturbance import NoiseProcess, SigmaRanges
from asnmpc.sim.estimator import PAPER_WINDOWS, MovingAverage
from asnmpc.sim.simulator import ClosedLoop, SimSettings
from asnmpc.track.library import TrackLibrary
from asnmpc.track.reference import ArcLengthPlanner
from asnmpc.track.track import Track
from asnmpc.vehicle.model import STATE_NAMES

PAPER_NOISE = {"xy": (0.1, 0.3), "psi": (0.008, 0.017), "v_lon": (0.5, 1.0), "v_lat": (0.5, 1.0), "psi_dot": (0.04, 0.08), "delta_f": (0.001, 0.0017)}


class _Jerks:
    """A controller that ignores its input and plays a fixed sequence of jerks (steering rate 0)."""

    name = "jerks"
    horizon = (39, 0.08)

    def __init__(self, jerks):
        self.jerks = list(jerks)
        self.k = 0

    def reset(self, x0):
        self.k = 0

    def step(self, x_meas, ref):
        j = self.jerks[self.k % len(self.jerks)]
        self.k += 1
        return np.array([j, 0.0]), StepInfo()


@pytest.fixture
def lib(tmp_path):
    return TrackLibrary(tmp_path)


def test_planned_acceleration_actuation_and_the_initial_acceleration(lib, ggv, vehicle):
    """Plant a over step k = a_0 + T_s j_k (the plan's node-1 value); the controller's a_0 at step k is the
    mean of the accelerations applied at steps k-1 and k-2."""
    track = lib.load("oval", ggv)
    jerks = [2.0, -1.0, 0.5, 3.0, -2.5, 1.0, 0.0, -0.5]
    loop = ClosedLoop(track, vehicle, _Jerks(jerks), SimSettings(duration_s=0.4))
    log = loop.run().log
    a_app, a_est, a_true = log["a_applied"].to_numpy(), log["est_a"].to_numpy(), log["a"].to_numpy()
    assert np.allclose(a_app, a_est + 0.08 * log["jerk"].to_numpy(), atol=1e-12)
    assert np.allclose(a_true[1:], a_app[:-1], atol=1e-12)  # held over the step: the plant integrates no jerk
    assert np.allclose(a_est[2:], 0.5 * (a_app[1:-1] + a_app[:-2]), atol=1e-12)
    assert a_est[1] == pytest.approx(0.5 * (a_true[0] + a_app[0]), abs=1e-12)  # right after the start: the two there are


def test_nmpc_plant_acceleration_is_the_plans_node_one_value(lib, ggv):
    cfg, _ = compose_config(["controller=nmpc", "track=oval", "sim.duration_s=0.6"])
    from asnmpc.experiments.build import build_controller, build_loop

    mpc = build_controller(cfg)
    loop = build_loop(cfg, mpc)
    loop.reset()
    for _ in range(20):
        loop.advance(1)
        assert mpc.last.status == "ok"
        assert loop.log()["a_applied"].iloc[-1] == pytest.approx(mpc.last.Z[7, 1], abs=1e-9)


def test_jerk_actuation_integrates_the_jerk(lib, ggv, vehicle):
    track = lib.load("oval", ggv)
    settings = SimSettings(duration_s=0.4, actuation="jerk", estimate_window={})
    log = ClosedLoop(track, vehicle, _Jerks([2.0, -1.0, 0.5]), settings).run().log
    a = log["a"].to_numpy()
    assert np.allclose(np.diff(a), 0.02 * log["jerk"].to_numpy()[:-1], atol=1e-12)


def test_the_compiled_moving_average_is_numpys_bit_for_bit(tmp_path):
    """Random measurements, headings over many turns and across the wrap, windows of 1-6, resets and a NaN: the C
    update (``estimator.c``) returns the numpy update's estimate exactly."""
    from asnmpc.native import NativeBuild

    rng = np.random.default_rng(3)
    windows = {name: int(rng.integers(1, 7)) for name in STATE_NAMES}
    fast, slow = MovingAverage(windows, NativeBuild(tmp_path)), MovingAverage(windows)
    assert fast.mode == "compiled" and slow.mode == "interpreted"
    for k in range(3000):
        z = rng.normal(0, [1e-3, 1.0, 1e3][k % 3], 8)
        z[2] = rng.choice([np.pi, -np.pi, 0.0, 40.0]) + rng.normal(0, 0.05)
        if k == 1500:
            z[4] = np.nan
        if k % 700 == 0:
            fast.reset(), slow.reset()
        np.testing.assert_array_equal(fast.update(z), slow.update(z))


@pytest.mark.parametrize("compiled", [False, True])
def test_moving_average_against_a_hand_computation(compiled, tmp_path):
    from asnmpc.native import NativeBuild

    rng = np.random.default_rng(0)
    Z = rng.normal(size=(12, 8))
    est = MovingAverage(PAPER_WINDOWS, NativeBuild(tmp_path) if compiled else None)
    for k, z in enumerate(Z):
        out = est.update(z)
        for i, name in enumerate(STATE_NAMES):
            n = min(PAPER_WINDOWS[name], k + 1)
            assert out[i] == pytest.approx(Z[k - n + 1 : k + 1, i].mean(), abs=1e-12), (k, name)
    est.reset()
    assert np.allclose(est.update(Z[0]), Z[0])


def test_moving_average_of_a_heading_across_the_wrap():
    est = MovingAverage({"psi": 4})
    for psi in (np.pi - 0.03, np.pi - 0.01, -np.pi + 0.01, -np.pi + 0.03):
        z = np.zeros(8)
        z[2] = psi
        out = est.update(z)
    assert np.angle(np.exp(1j * (out[2] - np.pi))) == pytest.approx(0.0, abs=1e-12)


def test_moving_average_divides_the_noise_by_the_root_of_its_window():
    z = 0.1 * np.random.default_rng(1).standard_normal((40_000, 8))
    est = MovingAverage(PAPER_WINDOWS)
    out = np.array([est.update(r) for r in z])[10:]
    sd = out.std(axis=0)
    expected = 0.1 / np.sqrt([PAPER_WINDOWS[n] for n in STATE_NAMES])
    assert np.allclose(sd, expected, rtol=0.03)


def _stadium(v: float) -> Track:
    """Two 400 m straights joined by half circles of 60 m, sampled every 2 m, at constant speed ``v``."""
    r, l, ds = 60.0, 400.0, 2.0
    pts = []
    for s in np.arange(0.0, 2 * l + 2 * np.pi * r, ds):
        if s < l:
            pts.append((s, 0.0))
        elif s < l + np.pi * r:
            a = (s - l) / r
            pts.append((l + r * np.sin(a), r - r * np.cos(a)))
        elif s < 2 * l + np.pi * r:
            pts.append((l - (s - l - np.pi * r), 2 * r))
        else:
            a = (s - 2 * l - np.pi * r) / r
            pts.append((-r * np.sin(a), r + r * np.cos(a)))
    x, y = np.array(pts).T
    n = len(x)
    return Track("stadium", x, y, np.full(n, v), np.full(n, 5.0), np.full(n, 5.0))


@pytest.mark.parametrize("v", [10.0, 23.0])
def test_arc_length_window_on_a_straight_at_constant_speed(v):
    """From the nearest line point (x = 100 m), the first line point more than T_p = 3.04 s ahead at v ends
    the window; the 39 points are evenly spaced in arc length along the straight."""
    track = _stadium(v)
    planner = ArcLengthPlanner(track, 39, 0.08)
    w = planner.window(100.7, 0.4, 0.0)
    length = w.s[-1] - w.s[0]
    assert w.x[0] == pytest.approx(100.0) and np.allclose(w.y, 0.0, atol=1e-9)
    assert np.allclose(np.diff(w.s), length / 38, rtol=1e-12) and np.allclose(np.diff(w.x), length / 38, rtol=1e-9)
    assert v * 3.04 < length <= v * 3.04 + 2.0 + 1e-9
    assert np.allclose(w.v, v) and np.allclose(w.yaw, 0.0, atol=1e-9)


def test_arc_length_window_wraps_across_the_start_line():
    track = _stadium(20.0)
    planner = ArcLengthPlanner(track, 39, 0.08)
    w = planner.window(track.x[-3], track.y[-3], track.yaw[-3])
    assert np.all(np.diff(w.s) > 0) and w.s[-1] > track.length
    assert np.allclose(np.diff(w.s), np.diff(w.s)[0])


def test_a_kept_arc_length_window_is_the_window_computed_afresh():
    """Along two laps in small steps, with the heading on its branch or one turn off (and back), a planner
    that hands out its kept window gives, bit for bit, what a new planner computes; its arrays are read-only."""
    track = _stadium(20.0)
    kept = ArcLengthPlanner(track, 39, 0.08)
    rng = np.random.default_rng(5)
    reused = 0
    previous = None
    for s in np.arange(0.0, 2 * track.length, 0.35):
        x, y, yaw = (float(f) for f in track.fields_at(("x", "y", "yaw"), s))
        psi = yaw + 2 * np.pi * rng.choice([0, 0, 0, 1, -1]) + rng.uniform(-0.3, 0.3)
        a = kept.window(x, y, psi, s_proj=s % track.length)
        b = ArcLengthPlanner(track, 39, 0.08).window(x, y, psi, s_proj=s % track.length)
        for name in ("x", "y", "yaw", "v", "s"):
            assert np.array_equal(getattr(a, name), getattr(b, name)), name
            assert not getattr(a, name).flags.writeable
        reused += a is previous
        previous = a
    assert reused > 0  # the test saw kept windows handed out again


def test_noise_reaches_the_controller_only(lib, ggv, vehicle):
    """With a controller that ignores its input, the true trajectory is the same bit for bit with and
    without noise, while the measurement differs."""
    track = lib.load("oval", ggv)
    settings = SimSettings(duration_s=2.0)
    noise = NoiseProcess(SigmaRanges(PAPER_NOISE), 100, 0.02, 30.0, seed=4)
    clean = ClosedLoop(track, vehicle, _Jerks([1.0, -0.5]), settings).run().log
    noisy = ClosedLoop(track, vehicle, _Jerks([1.0, -0.5]), settings, noise).run().log
    for name in STATE_NAMES:
        assert np.array_equal(clean[name].to_numpy(), noisy[name].to_numpy()), name
    assert np.array_equal(clean["ref_x"].to_numpy(), noisy["ref_x"].to_numpy())  # window from the true position
    assert not np.allclose(clean["meas_v_lon"], noisy["meas_v_lon"])
    assert np.array_equal(noisy["meas_a"].to_numpy(), noisy["a"].to_numpy())  # a is not measured with noise


def test_the_presets_compose():
    paper, _ = compose_config([])
    strict, _ = compose_config(["sim=strict"])
    assert (paper.sim.name, paper.sim.actuation, paper.sim.reference, paper.sim.reference_from, paper.sim.substeps) == (
        "paper", "planned_acceleration", "arc_length", "true", 4)
    assert paper.sim.estimate_window == PAPER_WINDOWS
    assert (strict.sim.actuation, strict.sim.reference, strict.sim.reference_from, strict.sim.substeps) == ("jerk", "retimed", "measured", 2)
    assert set(strict.sim.estimate_window.values()) == {1}


def test_a_composition_is_a_copy_of_the_one_kept():
    """``compose_config`` keeps its compositions: a caller's change to one stays its own, in the typed config and the node."""
    from asnmpc.experiments.config import _composed

    cfg, node = compose_config(["sim=strict", "seed=4"])
    cfg.sim.duration_s, node.sim.duration_s, cfg.vehicle.ggv.ay_max_mps2 = 1.0, 1.0, 1.0
    again, again_node = compose_config(["sim=strict", "seed=4"])
    _composed.cache_clear()
    fresh, fresh_node = compose_config(["sim=strict", "seed=4"])
    assert again == fresh and again_node == fresh_node and again.sim.duration_s == 110.0 and again.vehicle.ggv.ay_max_mps2 > 5


def test_the_compiled_plant_and_prediction_give_the_interpreted_loop_bit_for_bit(tmp_path):
    """``build_loop`` compiles the loop's own work (the plant's step, the projections, the moving average, the noise
    estimate's prediction): the log of a noisy run with the estimate is the interpreted loop's, value for value."""
    import pandas as pd

    from asnmpc.experiments.build import build_controller, build_loop

    logs = {}
    for compile_ in (True, False):
        cfg, _ = compose_config(["controller=baseline", "disturbance=paper", "estimator=innovation", "track.name=monteblanco",
                                 "sim.duration_s=6", "sim.reference_from=measured", f"controller.mpc.compile={compile_}", f"paths.cache_dir={tmp_path}"])
        loop = build_loop(cfg, build_controller(cfg))
        kinds = {loop._step.f.class_name(), loop.sigma_estimator._f.f.class_name()}
        assert kinds == ({"External"} if compile_ else {"SXFunction"})
        modes = {loop.truth_projector.mode, loop.planner.projector.mode, loop.estimator.mode}
        assert modes == {"compiled" if compile_ else "interpreted"}
        logs[compile_] = loop.run().log.drop(columns="solve_ms")  # (wall time)
    assert logs[True]["est_sigma_v_lon"].notna().any()
    pd.testing.assert_frame_equal(logs[True], logs[False], check_exact=True)


def test_a_restored_loop_goes_on_as_the_uninterrupted_run_bit_for_bit():
    """A noisy 20 s SNMPC run with the online estimate that the SNMPC assumes: snapshotted at a random step, run on
    from there with another kappa and n_u, then restored, it logs the uninterrupted run value for value; and so
    does a fresh loop built from the same config that restores the snapshot, pickled, with the log so far."""
    import pickle

    import pandas as pd

    from asnmpc.experiments.build import build_controller, build_loop

    cfg, _ = compose_config(["controller=snmpc", "disturbance=paper", "estimator=innovation", "controller.sigma_assumption=estimated",
                             "sim.duration_s=20", "seed=3"])
    loop = build_loop(cfg, build_controller(cfg))
    timings = ["solve_ms", "eval_ms", "qp_ms"]  # (wall time)
    full = loop.run().log.drop(columns=timings)
    assert full["est_sigma_v_lon"].notna().any() and len(full) == loop.n_steps
    k = int(np.random.default_rng(7).integers(100, loop.n_steps - 100))
    loop.reset()
    loop.advance(k)
    snap, with_log = loop.snapshot(), pickle.dumps(loop.snapshot(log=True))
    loop.controller.set_params(kappa=1.5, n_u=5)
    loop.advance(150)  # another future from the same state
    loop.restore(snap)
    loop.advance(loop.n_steps)
    pd.testing.assert_frame_equal(loop.log().drop(columns=timings), full, check_exact=True)
    other = build_loop(cfg, build_controller(cfg))
    other.restore(pickle.loads(with_log))
    assert other.k == k
    other.advance(other.n_steps)
    pd.testing.assert_frame_equal(other.log().drop(columns=timings), full, check_exact=True)
