"""``asnmpc bench --estimator``: how well and how fast the online noise estimate follows the noise's re-draws.

Each seed is one 110 s run of the static SNMPC under the ``accurate`` scenario (the paper noise, re-drawn
every 30 s) with ``estimator=innovation`` beside it, on each loop preset. For every period of the sigma
schedule, the estimate ``SETTLE_S`` after the period starts is compared with the period's true sigma, as
is every estimate after that until the next re-draw. Target (the estimator issue): within 20 % at 5 s for
v_lon, v_lat and the yaw rate, every period of every seed. The model's one-step error is measured on a
noise-free run of each loop (the innovations' RMS there).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from asnmpc.experiments.build import build_controller, build_loop
from asnmpc.experiments.config import compose_config
from asnmpc.experiments.executor import run_all
from asnmpc.sim.disturbance import SIGMA_KEYS, SIGMA_W_KEYS

SIMS = ("paper", "strict")
TARGET_STATES = SIGMA_W_KEYS  # the sigmas the SNMPC assumes
SETTLE_S = 5.0
TOLERANCE = 0.2
BASE = ["controller=snmpc", "scenario=accurate", "estimator=innovation"]
NOISE_FREE = ["controller=snmpc", "controller.sigma_assumption=fixed", "disturbance=none", "estimator=innovation"]
PERIOD_COLUMNS = ["sim", "seed", "t_start_s", "state", "sigma_true", "sigma_est_5s", "rel_err_5s", "max_abs_rel_err_after_5s"]
SUMMARY_COLUMNS = ["sim", "state", "seeds", "periods", "max_abs_rel_err_5s", "mean_abs_rel_err_5s", "max_abs_rel_err_after_5s",
                   "model_error_std", "met"]


def period_errors(sim: str, seed: int, overrides: list[str]) -> tuple[list[dict], pd.DataFrame]:
    """One run: a row per (period, sigma key) with the estimate's relative error ``SETTLE_S`` into the period
    and its largest after that; and the run's log of the estimates and the true sigmas over time."""
    cfg, _ = compose_config([*BASE, f"sim={sim}", f"seed={seed}", *overrides])
    loop = build_loop(cfg, build_controller(cfg))
    result = loop.run()
    log = result.log
    t = log["t"].to_numpy()
    rows = []
    for period in result.sigma_schedule:
        t0, t1 = period["t_start_s"], period["t_start_s"] + cfg.disturbance.period_s
        after = (t >= t0 + SETTLE_S - 1e-9) & (t < t1 - 1e-9)
        if not after.any():
            continue
        k5 = int(np.argmax(after))
        for key in SIGMA_KEYS:
            est = log[f"est_sigma_{key}"].to_numpy()
            rel = est / period[key] - 1.0
            rows.append({"sim": sim, "seed": seed, "t_start_s": t0, "state": key, "sigma_true": period[key], "sigma_est_5s": est[k5],
                         "rel_err_5s": rel[k5], "max_abs_rel_err_after_5s": float(np.max(np.abs(rel[after])))})
    truth = pd.DataFrame(result.sigma_schedule).iloc[np.arange(len(t)) // loop.noise.period_steps]
    series = pd.DataFrame({"t": t, **{f"est_{k}": log[f"est_sigma_{k}"].to_numpy() for k in TARGET_STATES},
                           **{f"true_{k}": truth[k].to_numpy() for k in TARGET_STATES}})
    return rows, series


def model_error(sim: str, overrides: list[str]) -> dict[str, float]:
    """The innovations' RMS per state on a noise-free run of the loop ``sim``: the model's one-step error."""
    cfg, _ = compose_config([*NOISE_FREE, f"sim={sim}", *overrides])
    loop = build_loop(cfg, build_controller(cfg))
    loop.run()
    return loop.sigma_estimator.innovation_rms()


def summarize(periods: pd.DataFrame, model_errors: dict[str, dict[str, float]]) -> pd.DataFrame:
    """One row per (loop, sigma key); ``met`` for the target states: every period within ``TOLERANCE`` at ``SETTLE_S``."""
    rows = []
    for (sim, key), g in sorted(periods.groupby(["sim", "state"]), key=lambda item: (SIMS.index(item[0][0]), SIGMA_KEYS.index(item[0][1]))):
        err = g["rel_err_5s"].abs()
        states = {"xy": ("x_pos", "y_pos")}.get(key, (key,))
        m = float(np.sqrt(np.mean([model_errors[sim][s] ** 2 for s in states])))
        rows.append({"sim": sim, "state": key, "seeds": g["seed"].nunique(), "periods": len(g), "max_abs_rel_err_5s": float(err.max()),
                     "mean_abs_rel_err_5s": float(err.mean()), "max_abs_rel_err_after_5s": float(g["max_abs_rel_err_after_5s"].max()),
                     "model_error_std": m, "met": bool(err.max() <= TOLERANCE) if key in TARGET_STATES else None})
    return pd.DataFrame(rows, columns=SUMMARY_COLUMNS)


def _job(kind: str, sim: str, seed: int, overrides: list[str]) -> tuple:
    """A worker's job: a noisy run's period rows (with seed 0's series), or a loop's noise-free model error."""
    if kind == "model_error":
        return kind, sim, model_error(sim, overrides)
    rows, series = period_errors(sim, seed, overrides)
    return kind, sim, (rows, series if seed == 0 else None)


def run_estimator_bench(seeds: int, overrides: list[str], workers: int | None = None, on_run=None):
    """``seeds`` runs per loop in ``SIMS`` and a noise-free one each, on a local pool of ``workers``.

    Returns the period rows, the summary (``summarize``), the model errors by loop and seed 0's series by loop.
    """
    jobs = [("run", sim, seed, overrides) for sim in SIMS for seed in range(seeds)] + [("model_error", sim, 0, overrides) for sim in SIMS]
    rows, errors, series = [], {}, {}
    for kind, sim, value in run_all(_job, jobs, "local", workers):
        if kind == "model_error":
            errors[sim] = value
        else:
            rows += value[0]
            if value[1] is not None:
                series[sim] = value[1]
        if on_run is not None:
            on_run()
    periods = pd.DataFrame(rows, columns=PERIOD_COLUMNS).sort_values(["sim", "seed", "t_start_s", "state"], kind="stable", ignore_index=True)
    return periods, summarize(periods, errors), errors, {sim: series[sim] for sim in SIMS}
