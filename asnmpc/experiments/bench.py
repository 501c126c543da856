"""``asnmpc bench``: solver timing in closed loop, one row per controller configuration."""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import pandas as pd

from asnmpc.control.mpc import Mpc
from asnmpc.experiments.build import build_controller, build_loop, solver_cache
from asnmpc.experiments.config import AppConfig

COLUMNS = ["controller", "n_u", "kappa", "calls", "median_ms", "p95_ms", "p99_ms", "max_ms", "eval_ms", "qp_ms", "lap_wall_s", "build_s", "stop_reason"]
LAP_S = 110.0


def default_rows(kappa: float = 0.42) -> list[tuple[str, int, float]]:
    """The NMPC, and the SNMPC with n_u = 5, 25 and 38 at kappa = 0.42."""
    return [("nmpc", 0, 0.0), ("snmpc", 5, kappa), ("snmpc", 25, kappa), ("snmpc", 38, kappa)]


def bench_row(cfg: AppConfig, controller: str, n_u: int, kappa: float, calls: int, warmup: int) -> dict:
    """Run ``warmup + calls`` closed-loop steps and time the controller calls after the warm-up."""
    sim = dataclasses.replace(cfg.sim, duration_s=(calls + warmup) * cfg.sim.dt)
    c = dataclasses.replace(cfg, sim=sim)
    settings = dataclasses.replace(cfg.controller.mpc, dt_call=cfg.sim.dt, n_u=n_u, kappa=kappa)
    t0 = time.perf_counter()
    mpc = Mpc(cfg.vehicle, settings, solver_cache(cfg), stochastic=(controller == "snmpc"))
    build_s = time.perf_counter() - t0
    c = dataclasses.replace(c, controller=dataclasses.replace(cfg.controller, name=controller))
    loop = build_loop(c, mpc)
    t0 = time.perf_counter()
    res = loop.run()
    wall = time.perf_counter() - t0
    log = res.log.iloc[warmup:]
    ms = log["solve_ms"].to_numpy()
    steps = len(res.log)
    return {
        "controller": controller,
        "n_u": n_u,
        "kappa": kappa,
        "calls": int(len(ms)),
        "median_ms": float(np.median(ms)) if len(ms) else np.nan,
        "p95_ms": float(np.percentile(ms, 95)) if len(ms) else np.nan,
        "p99_ms": float(np.percentile(ms, 99)) if len(ms) else np.nan,
        "max_ms": float(ms.max()) if len(ms) else np.nan,
        "eval_ms": float(log["eval_ms"].median()) if len(ms) else np.nan,
        "qp_ms": float(log["qp_ms"].median()) if len(ms) else np.nan,
        "lap_wall_s": wall / steps * (LAP_S / cfg.sim.dt),
        "build_s": build_s,
        "stop_reason": res.summary["stop_reason"],
    }


def run_bench(cfg: AppConfig, calls: int, warmup: int, on_row=None) -> pd.DataFrame:
    rows = []
    for controller, n_u, kappa in default_rows():
        rows.append(bench_row(cfg, controller, n_u, kappa, calls, warmup))
        if on_row is not None:
            on_row(rows[-1])
    return pd.DataFrame(rows, columns=COLUMNS)


RL_COLUMNS = ["executor", "workers", "env_steps", "env_steps_per_s", "vs_local", "mpc_calls_per_s", "wall_s"]


def rl_row(cfg: AppConfig, workers: int, steps: int, executor: str = "local", address: str | None = None) -> dict:
    """Environment steps per second with ``workers`` parallel environments (on ``executor``) and random actions."""
    import functools

    from asnmpc.experiments.env_factory import build_env
    from asnmpc.rl.ppo import vector_env, worker

    vec = vector_env([worker(functools.partial(build_env, cfg)) for _ in range(workers)], executor, address)
    try:
        vec.seed(cfg.seed)
        vec.reset()
        n_switch = vec.get_attr("n_switch")[0]
        vec.action_space.seed(cfg.seed)
        done = 0
        t0 = time.perf_counter()
        while done < steps:
            vec.step(np.array([vec.action_space.sample() for _ in range(workers)]))
            done += workers
        wall = time.perf_counter() - t0
    finally:
        vec.close()
    return {"executor": executor, "workers": workers, "env_steps": done, "env_steps_per_s": done / wall, "vs_local": np.nan,
            "mpc_calls_per_s": done * n_switch / wall, "wall_s": wall}


def rl_plan(executor: str = "local") -> list[tuple[str, int]]:
    """The rows of ``bench --rl``: 1 and 2 local workers, then as many on ``executor`` when it is not local."""
    return [(e, w) for e in dict.fromkeys(("local", executor)) for w in (1, 2)]


def run_rl_bench(cfg: AppConfig, steps: int, executor: str = "local", address: str | None = None, on_row=None) -> pd.DataFrame:
    """``rl_plan``'s rows; ``vs_local`` is a row's env steps/s over the local row with as many workers (same run)."""
    rows = []
    for ex, workers in rl_plan(executor):
        rows.append(rl_row(cfg, workers, steps, ex, address))
        if on_row is not None:
            on_row(rows[-1])
    table = pd.DataFrame(rows, columns=RL_COLUMNS)
    local = table[table.executor == "local"].set_index("workers").env_steps_per_s
    table["vs_local"] = table.env_steps_per_s / table.workers.map(local)
    return table


# Closed-loop quality on a real race line (issue: SNMPC, "Closed-loop quality"; issue: the authors' closed
# loop): the SNMPC at kappa 0.42 and n_u 25 assuming sigma_w = [0.8, 0.35, 0.035], without noise and under
# the fixed ``quality`` noise.
QUALITY_OVERRIDES = ["track=monteblanco", "controller=snmpc", "controller.sigma_assumption=fixed", "controller.mpc.sigma_w=[0.8,0.35,0.035]",
                     "controller.mpc.kappa=0.42", "controller.mpc.n_u=25"]
# (disturbance preset, target max |e_lat| m, target RMS m, the authors' max and RMS m)
QUALITY_CASES = (("none", 0.8, 0.2, 0.76, 0.19), ("quality", 0.8, 0.25, 0.72, 0.22))
QUALITY_COLUMNS = ["disturbance", "max_abs_e_lat_m", "rms_e_lat_m", "target_max_m", "target_rms_m", "authors_max_m", "authors_rms_m",
                   "failed_calls", "steps_h_above_1", "met", "lap_time_s", "wall_s"]
# Robustification under the ``quality`` noise: kappa 0.42 against 0.03 on the same seeds (common noise).
# The authors' SNMPC, run on this line: max |e_lat| 0.70 against 0.73 m, 17.5 against 27 of 5,500 steps
# with the true h above 1 (mean of seeds 1 and 2). Target: kappa 0.42 costs at most 10 % of max |e_lat|
# and has fewer steps with h > 1.
ROBUST_SEEDS = (1, 2)
ROBUST_KAPPAS = (0.03, 0.42)
ROBUST_MAX_RATIO = 1.10
ROBUST_COLUMNS = ["kappa", "seed", "max_abs_e_lat_m", "rms_e_lat_m", "steps_h_above_1", "failed_calls"]


def _run_figures(cfg: AppConfig) -> dict:
    """One closed-loop run of ``cfg``: its summary with the failed calls and the steps with the true h above 1."""
    controller = build_controller(cfg)
    loop = build_loop(cfg, controller)
    t0 = time.perf_counter()
    res = loop.run()
    s = dict(res.summary)
    s["failed_calls"] = s["infeasible_calls"]  # every status other than ok
    s["steps_h_above_1"] = int((res.log["h"] > 1.0).sum())
    s["wall_s"] = time.perf_counter() - t0
    return s


def quality_row(cfg: AppConfig, target_max: float, target_rms: float | None, authors: tuple[float, float]) -> dict:
    """One closed-loop run of ``cfg`` (a quality case) and its figures against the targets."""
    s = _run_figures(cfg)
    met = s["max_abs_e_lat_m"] <= target_max and (target_rms is None or s["rms_e_lat_m"] <= target_rms) and s["failed_calls"] == 0
    return {
        "disturbance": cfg.disturbance.name, "max_abs_e_lat_m": s["max_abs_e_lat_m"], "rms_e_lat_m": s["rms_e_lat_m"],
        "target_max_m": target_max, "target_rms_m": target_rms, "authors_max_m": authors[0], "authors_rms_m": authors[1],
        "failed_calls": s["failed_calls"], "steps_h_above_1": s["steps_h_above_1"], "met": bool(met), "lap_time_s": s["lap_time_s"],
        "wall_s": s["wall_s"],
    }


def run_quality(cases: list[tuple[AppConfig, tuple]], on_row=None) -> pd.DataFrame:
    """``cases``: (config, (disturbance, target max, target RMS, authors' max, authors' RMS)) pairs."""
    rows = []
    for cfg, (_, target_max, target_rms, a_max, a_rms) in cases:
        rows.append(quality_row(cfg, target_max, target_rms, (a_max, a_rms)))
        if on_row is not None:
            on_row(rows[-1])
    return pd.DataFrame(rows, columns=QUALITY_COLUMNS)


def run_robustification(cfgs: list[tuple[float, int, AppConfig]], on_row=None) -> pd.DataFrame:
    """``cfgs``: (kappa, seed, config) triples; one row per run."""
    rows = []
    for kappa, seed, cfg in cfgs:
        s = _run_figures(cfg)
        rows.append({"kappa": kappa, "seed": seed, **{k: s[k] for k in ROBUST_COLUMNS[2:]}})
        if on_row is not None:
            on_row(rows[-1])
    return pd.DataFrame(rows, columns=ROBUST_COLUMNS)


def robustification_verdict(table: pd.DataFrame) -> dict:
    """Means over the seeds at the lower and the higher kappa, their ratio and whether the target holds."""
    lo, hi = min(table.kappa), max(table.kappa)
    m = table.groupby("kappa")[["max_abs_e_lat_m", "rms_e_lat_m", "steps_h_above_1"]].mean()
    ratio = float(m.loc[hi, "max_abs_e_lat_m"] / m.loc[lo, "max_abs_e_lat_m"])
    fewer = bool(m.loc[hi, "steps_h_above_1"] < m.loc[lo, "steps_h_above_1"])
    return {"kappa_low": lo, "kappa_high": hi, "max_ratio": ratio, "steps_h_above_1_low": float(m.loc[lo, "steps_h_above_1"]),
            "steps_h_above_1_high": float(m.loc[hi, "steps_h_above_1"]), "met": bool(ratio <= ROBUST_MAX_RATIO and fewer)}


# Where a training's hour goes (``bench --train``): a short training of whole rollouts, timed by part.
TRAIN_COLUMNS = ["part", "seconds", "s_per_1000_steps", "share"]


def train_breakdown(cfg: AppConfig, node, rollouts: int, n_envs: int, folder) -> tuple[pd.DataFrame, float]:
    """Train ``rollouts`` rollouts of ``ppo.n_steps`` x ``n_envs`` steps in ``folder`` (from scratch, with the
    config's selection and checkpoints) and return the time of each part (``rl.profile.PARTS``) with the
    steps/h of the whole."""
    from asnmpc.experiments.train import run_training
    from asnmpc.rl.profile import TrainProfile

    steps = rollouts * cfg.ppo.n_steps * n_envs
    cfg = dataclasses.replace(cfg, ppo=dataclasses.replace(cfg.ppo, total_steps=steps),
                              paths=dataclasses.replace(cfg.paths, runs_dir=str(folder)))
    profile = TrainProfile()
    run_training(cfg, node, [], n_envs, show=False, say=lambda _: None, profile=profile)
    return pd.DataFrame(profile.table(), columns=TRAIN_COLUMNS), profile.steps_per_hour


# What the oracle costs (``bench --oracle``): its choice timed at the first intervals of a run, per noise kind.
ORACLE_COLUMNS = ["noise", "candidates", "draws", "lookahead", "intervals", "s_per_interval", "s_per_candidate_run"]


def oracle_cost(cfg: AppConfig, intervals: int) -> pd.DataFrame:
    """Seconds per interval of the oracle's choice, and per candidate and draw (one look-ahead of the loop), over
    ``intervals`` intervals from the configured start, for the clairvoyant and the sampled noise."""
    from asnmpc.experiments.env_factory import build_env, evaluation_config
    from asnmpc.rl.oracle import Oracle

    rows = []
    for noise in ("clairvoyant", "sampled"):
        c = evaluation_config(dataclasses.replace(cfg, oracle=dataclasses.replace(cfg.oracle, noise=noise)))
        env = build_env(c)
        oracle = Oracle(env, c.oracle, c.seed)
        env.reset(seed=c.seed, options={"noise_seed": c.seed, "start_s": c.sim.start_s})
        draws = c.oracle.draws if noise == "sampled" else 1
        wall = 0.0
        for _ in range(intervals):
            t0 = time.perf_counter()
            action, _ = oracle.choose()
            wall += time.perf_counter() - t0
            env.step(action)
        n = len(c.oracle.grid)
        rows.append({"noise": noise, "candidates": n, "draws": draws, "lookahead": c.oracle.lookahead, "intervals": intervals,
                     "s_per_interval": wall / intervals, "s_per_candidate_run": wall / intervals / (n * draws)})
    return pd.DataFrame(rows, columns=ORACLE_COLUMNS)
