"""The oracle (``asnmpc-oracle``): its choice, its scores against the paper's reward replayed by hand, and a
one-pair grid against the static SNMPC."""

import numpy as np
import pandas as pd
import pytest

from asnmpc.experiments.config import compose_config
from asnmpc.experiments.env_factory import build_env, evaluation_config, rl_overrides
from asnmpc.experiments.jobs import Job, run_job
from asnmpc.rl.oracle import Oracle, OracleSettings

# A short horizon (T_p 0.96 s, intervals of 38 steps) and 6 s runs on the synthetic layout.
SHORT = ["controller.mpc.N=12", "controller.mpc.n_u=8", "sim.duration_s=6", "track=monteblanco-synth", "controller.mpc.kappa=0.4"]
TIMINGS = ["solve_ms", "eval_ms", "qp_ms"]


def _env(*overrides):
    cfg, _ = compose_config(rl_overrides(["adapt=both", *SHORT, *overrides]))
    cfg = evaluation_config(cfg)
    env = build_env(cfg)
    env.reset(seed=0, options={"noise_seed": 3, "start_s": 740.0})  # braking into the first hairpin
    return env


def _reward_by_hand(log: pd.DataFrame, h_tolerance: float, stop: str | None) -> float:
    """The paper's Eq. 6 with A = 1 and sigma_lat = 1 m, from an interval's log."""
    if (log.status != "ok").any():
        return -1.0
    if (log.h > 1.0 + h_tolerance).any() or stop == "off_track":
        return 0.0
    return float(np.exp(-log.e_lat.abs().max()))


@pytest.mark.parametrize("noise", ["clairvoyant", "sampled"])
def test_each_score_is_the_reward_of_its_replayed_interval_and_the_best_is_chosen(noise):
    env = _env()
    env.step(env.codec.encode(0.4, 8))  # into the run
    settings = OracleSettings(noise=noise, draws=2, lookahead=1, kappa=[0.0, 0.4, 2.0], n_u=[2, 8])
    oracle = Oracle(env, settings, seed=5)
    before = env.snapshot()
    z_before = env.loop.noise._z.copy()
    action, scores = oracle.choose()
    assert len(scores) == 6
    best = max(scores, key=lambda r: r[2])
    assert (action == oracle.action(best[0], best[1])).all()
    np.testing.assert_array_equal(env.loop.noise._z, z_before)  # the run's own noise is back
    assert env.loop.k == before["loop"]["k"]
    for kappa, n_u, score in scores:
        replayed = []
        for draw in ([None] if noise == "clairvoyant" else [0, 1]):
            env.restore(before)
            k0 = env.loop.k
            if draw is not None:
                env.loop.noise.redraw(k0, np.random.default_rng([5, k0, draw]))
            env.mpc.set_params(kappa=kappa, n_u=n_u)
            env.loop.advance(env.n_switch)
            replayed.append(_reward_by_hand(env.loop.log(k0, env.loop.k), env.loop.cfg.h_tolerance, env.loop.stop_reason))
        assert score == pytest.approx(np.mean(replayed), abs=1e-12), (kappa, n_u)
    if noise == "sampled":
        assert len({round(s, 12) for _, _, s in scores}) > 1


def test_a_kappa_oracle_scores_each_kappa_at_the_fixed_n_u_as_the_both_oracle_does():
    """adapt=kappa: the candidates are the grid's kappa at the controller's n_u (8 here; the grid's n_u is not used),
    each scored as the both oracle scores the same pair from the same state, and the choice is the kappa agent's action."""
    envs = {mode: _env(f"adapt={mode}") for mode in ("both", "kappa")}
    for env in envs.values():
        env.step(env.codec.encode(0.4, 8))
    oracle = Oracle(envs["kappa"], OracleSettings(lookahead=1, kappa=[0.0, 0.4, 2.0], n_u=[2, 5]), seed=5)
    assert oracle.grid == [(0.0, 8), (0.4, 8), (2.0, 8)]
    action, scores = oracle.choose()
    _, expected = Oracle(envs["both"], OracleSettings(lookahead=1, kappa=[0.0, 0.4, 2.0], n_u=[8]), seed=5).choose()
    assert scores == expected
    best = max(scores, key=lambda r: r[2])
    assert envs["kappa"].action_space.contains(action) and envs["kappa"].codec.decode(action) == (best[0], 8)


def test_a_one_pair_grid_is_the_static_snmpc_bit_for_bit(tmp_path):
    """The clairvoyant oracle with the grid {(0.4, 8)} runs the static SNMPC at kappa 0.4 and n_u 8: the same log."""
    base = [*SHORT, "oracle.kappa=[0.4]", "oracle.n_u=[8]", "sim.start_s=740"]
    oracle = run_job(Job("asnmpc-oracle", "accurate", "monteblanco-synth", 2), base, tmp_path / "oracle")
    static = run_job(Job("ssnmpc-k0.4-n8", "accurate", "monteblanco-synth", 2), base, tmp_path / "static")
    logs = [pd.read_parquet(tmp_path / name / "log.parquet").drop(columns=TIMINGS) for name in ("oracle", "static")]
    pd.testing.assert_frame_equal(*logs, check_exact=True)
    assert oracle["max_abs_e_lat_m"] == static["max_abs_e_lat_m"]
    table = pd.read_csv(tmp_path / "oracle" / "oracle.csv")
    assert list(table.columns) == ["interval", "t_s", "s_m", "kappa", "n_u", "score", "chosen"]
    assert table.chosen.all() and (table.kappa == 0.4).all() and (table.n_u == 8).all()
    assert list(table.interval) == list(range(len(table))) and len(table) >= 3


def test_eval_runs_the_oracle_and_gathers_its_choices(tmp_path):
    """``asnmpc eval --controller asnmpc-oracle-sampled-e_lat``: the study's oracle.csv.gz is its jobs' tables, each row
    with its job's keys, one choice per interval."""
    from cli_run import run_cli

    r = run_cli("eval", "--track", "monteblanco-synth", "--seeds", "2", "--controller", "ssnmpc", "--controller", "asnmpc-oracle-sampled-e_lat",
                *SHORT, "sim.duration_s=3", "sim.start_s=740", "oracle.kappa=[0,1]", "oracle.n_u=[8]", "oracle.draws=2",
                f"paths.runs_dir={tmp_path}", timeout=600)
    assert r.returncode == 0, r.stderr
    (folder,) = (tmp_path / "eval").iterdir()
    table = pd.read_csv(folder / "oracle.csv.gz")
    jobs = sorted(folder.glob("jobs/asnmpc-oracle-sampled-e_lat__*/oracle.csv"))
    assert len(jobs) == 2 and len(table) == sum(len(pd.read_csv(j)) for j in jobs)
    assert list(table.columns[:4]) == ["controller", "scenario", "track", "seed"] and set(table.seed) == {0, 1}
    assert (table.controller == "asnmpc-oracle-sampled-e_lat").all()
    assert (table.groupby(["seed", "interval"]).chosen.sum() == 1).all()
    runs = pd.read_csv(folder / "runs.csv")
    assert set(runs.controller) == {"ssnmpc", "asnmpc-oracle-sampled-e_lat"}


def test_the_ceiling_study_tables_the_oracle_against_the_default_and_the_best_static_pair(tmp_path):
    from cli_run import run_cli

    r = run_cli("ablate", "--study", "ceiling", "--quick", "sim.duration_s=3", "oracle.kappa=[0,1]", "oracle.n_u=[5,25]",
                f"paths.runs_dir={tmp_path}", timeout=900)
    assert r.returncode == 0, r.stderr
    (folder,) = (tmp_path / "ablate").iterdir()
    table = pd.read_csv(folder / "ceiling.csv", keep_default_na=False)
    runs = pd.read_csv(folder / "runs.csv")
    statics = {"ssnmpc-k0-n5", "ssnmpc-k0-n25", "ssnmpc-k1-n5", "ssnmpc-k1-n25"}
    assert set(runs.controller) == {"ssnmpc", "asnmpc", "asnmpc-oracle-clairvoyant-reward", *statics}
    assert set(runs.scenario) == {"accurate", "inaccurate"} and set(runs.track) == {"monteblanco"}
    for scenario, rows in table.groupby("scenario"):
        assert list(rows.role) == ["static default", "best static pair", "shipped both", "oracle"]
        best = rows[rows.role == "best static pair"].controller.iloc[0]
        here = runs[(runs.scenario == scenario) & runs.controller.isin(statics)]
        feasible = here[here.infeasible_calls == here.infeasible_calls.min()]
        assert best == feasible.loc[feasible.max_abs_e_lat_m.idxmin(), "controller"]  # the closest of the most feasible
        assert rows[rows.role == "best static pair"]["gain over best static [%]"].iloc[0] == ""
        oracle = rows[rows.role == "oracle"].iloc[0]
        assert oracle["kappa picked"] and oracle["n_u picked"].startswith(("5: ", "25: "))
    assert len(pd.read_csv(folder / "oracle.csv.gz"))
    assert {p.name for p in (folder / "plots").iterdir()} >= {f"{s}_monteblanco_decisions.png" for s in ("accurate", "inaccurate")}
