"""The online noise estimate: on a synthetic signal with known sigmas (the vehicle model's own trajectory
plus Gaussian noise that steps to new sigmas), in the closed loop that feeds it to the SNMPC, and in
``bench --estimator``."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from cli_run import run_cli

from asnmpc.sim.sigma_estimator import EstimatorSettings, InnovationEstimator
from asnmpc.vehicle.model import NX, step_function
from asnmpc.fastcall import FastCall

DT = 0.02
# Per-state sigma (x, y, psi, v_lon, v_lat, psi_dot, delta_f; a is clean) before and after the step at T_STEP.
SIGMA_A = np.array([0.2, 0.2, 0.012, 0.6, 0.9, 0.05, 0.0012, 0.0])
SIGMA_B = np.array([0.1, 0.1, 0.016, 1.0, 0.5, 0.08, 0.0016, 0.0])
T_STEP, T_END = 20.0, 40.0


def _synthetic(vehicle, seed: int):
    """A cornering trajectory of the model itself (20 m/s, steering that swings +-0.04 rad), measured with noise."""
    step = FastCall(step_function(vehicle, DT, 4))
    n = int(T_END / DT)
    x = np.array([0.0, 0.0, 0.0, 20.0, 0.0, 0.0, 0.0, 0.0])
    rng = np.random.default_rng(seed)
    xs, us = np.empty((n, NX)), np.empty((n, 2))
    for k in range(n):
        u = np.array([0.0, 0.04 * 2 * np.pi / 8.0 * np.cos(2 * np.pi * k * DT / 8.0)])  # delta_f = 0.04 sin(2 pi t / 8 s)
        xs[k], us[k] = x, u
        step.args[0][:], step.args[1][:] = x, u
        step()
        x = step.res[0].copy()
    sigma = np.where((np.arange(n) * DT < T_STEP)[:, None], SIGMA_A, SIGMA_B)
    return xs + sigma * rng.standard_normal((n, NX)), us


def _estimates(vehicle, seed: int, settings: EstimatorSettings) -> np.ndarray:
    """The estimate after each measurement (NaN before it is ready), columns by SIGMA_KEYS."""
    z, u = _synthetic(vehicle, seed)
    est = InnovationEstimator(vehicle, settings, DT, 4)
    out = np.full((len(z), 6), np.nan)
    for k in range(len(z)):
        est.update(z[k])
        if est.ready:
            out[k] = list(est.sigma().values())
        est.predict(z[k], u[k])
    return out


KEY_STATES = {"xy": 0, "psi": 2, "v_lon": 3, "v_lat": 4, "psi_dot": 5, "delta_f": 6}  # by SIGMA_KEYS order


def test_the_estimate_finds_known_sigmas_and_follows_a_step_within_five_seconds(vehicle):
    settings = EstimatorSettings(name="innovation", window_s=4.0, warmup_s=1.0)
    runs = np.array([_estimates(vehicle, seed, settings) for seed in range(4)])
    t = np.arange(runs.shape[1]) * DT
    truth = np.where((t < T_STEP)[:, None], SIGMA_A[list(KEY_STATES.values())], SIGMA_B[list(KEY_STATES.values())])
    rel = runs / truth - 1.0
    settled = ((t >= 5.0) & (t < T_STEP)) | (t >= T_STEP + 5.0)
    # Unbiased: averaged over the settled steps of 4 runs, each sigma within 3 % (the previous noise that the
    # step carries through the Jacobian adds 30-60 % to the variance of the v_lat and yaw-rate innovations).
    assert np.all(np.abs(np.nanmean(rel[:, settled], axis=(0, 1))) < 0.03), np.nanmean(rel[:, settled], axis=(0, 1))
    # Within 20 % five seconds after the step, in every run, and never NaN once ready.
    k5 = int(round((T_STEP + 5.0) / DT))
    assert np.all(np.abs(rel[:, k5]) < 0.2), rel[:, k5]
    assert not np.isnan(runs[:, int(1.0 / DT):]).any() and np.isnan(runs[:, : int(1.0 / DT) - 1]).all()


def test_without_the_jacobian_term_the_innovations_overstate_the_sigmas(vehicle):
    """The innovations' own RMS overstates the velocities' and yaw rate's sigma by the previous noise that the
    step carries; the estimate removes it."""
    z, u = _synthetic(vehicle, 0)
    est = InnovationEstimator(vehicle, EstimatorSettings(name="innovation", window_s=T_STEP - 1.0), DT, 4)
    k_end = int(T_STEP / DT) - 1
    for k in range(k_end):
        est.update(z[k])
        est.predict(z[k], u[k])
    raw, sigma = est.innovation_rms(), est.sigma()
    for key, i in (("v_lon", 3), ("v_lat", 4), ("psi_dot", 5)):
        assert raw[key] / SIGMA_A[i] > 1.25, key
        assert abs(sigma[key] / SIGMA_A[i] - 1.0) < 0.05, key


def test_model_error_is_subtracted(vehicle):
    """A model error given as m: the estimate is sqrt(s) for innovations of variance s (1 + J^2) + m^2."""
    plain = _estimates(vehicle, 1, EstimatorSettings(name="innovation", window_s=8.0))
    known = _estimates(vehicle, 1, EstimatorSettings(name="innovation", window_s=8.0, model_error_std={"v_lon": 0.3}))
    k = int(15.0 / DT)
    assert known[k, 2] ** 2 == pytest.approx(plain[k, 2] ** 2 - 0.3**2 / (1 + 1.0), rel=0.02)  # J_v_lon,v_lon ~ 1


def test_the_snmpc_assumes_the_estimate(tmp_path):
    from asnmpc.experiments.build import build_controller, build_loop
    from asnmpc.experiments.config import compose_config

    cfg, _ = compose_config(["controller=snmpc", "scenario=inaccurate", "estimator=innovation", "controller.sigma_assumption=estimated",
                             "sim.duration_s=3", "controller.mpc.N=12", "controller.mpc.n_u=8"])
    mpc = build_controller(cfg)
    loop = build_loop(cfg, mpc)
    loop.reset()
    assert list(mpc.sigma_w) == [0.8, 0.35, 0.035]  # the scenario's prior until the estimate is ready
    loop.advance(loop.n_steps)
    log = loop.log()
    last = log.iloc[-1]
    assert np.isnan(log["est_sigma_v_lon"].iloc[0]) and not np.isnan(last["est_sigma_v_lon"])
    est = loop.sigma_estimator.sigma()
    np.testing.assert_allclose(mpc.sigma_w, [est["v_lon"], est["v_lat"], est["psi_dot"]])
    true = loop.noise.sigma_at(loop.k - 1)
    assert 0.6 < est["v_lon"] / true["v_lon"] < 1.4  # 2 s of data: near the truth, far from the prior's v_lat
    loop.reset()
    assert list(mpc.sigma_w) == [0.8, 0.35, 0.035]


def test_bench_estimator_writes_its_tables(tmp_path):
    r = run_cli("bench", "--estimator", "--seeds", "1", "--workers", "2", "sim.duration_s=12", "disturbance.period_s=6", "controller.mpc.N=12",
                "controller.mpc.n_u=8", "--out", str(tmp_path / "e.csv"), f"paths.runs_dir={tmp_path}", timeout=600)
    assert r.returncode == 0, r.stderr
    table = pd.read_csv(tmp_path / "e.csv")
    assert list(zip(table.sim, table.state))[:6] == [("paper", k) for k in KEY_STATES]
    assert (table.periods == 2).all() and (table.model_error_std == 0).all()  # the model is the plant: no one-step error
    (folder,) = (tmp_path / "bench").iterdir()
    periods = pd.read_csv(folder / "estimator_periods.csv")
    assert len(periods) == 2 * 2 * 6 and (folder / "estimator.png").stat().st_size > 5000
    assert np.allclose(table.max_abs_rel_err_5s, [periods[(periods.sim == s) & (periods.state == k)].rel_err_5s.abs().max()
                                                  for s, k in zip(table.sim, table.state)])
