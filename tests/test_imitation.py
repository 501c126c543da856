"""DAgger (rl/imitation.py): behaviour cloning reproduces a known teacher on held-back observations, and a run stopped
at any interval resumes to the data set and the policy of the run that was never stopped."""

from __future__ import annotations

import shutil

import gymnasium as gym
import numpy as np
import pandas as pd
import pytest
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv

from asnmpc.rl.imitation import DATASET, DaggerSettings, clone, dagger


class _Spaces(gym.Env):
    """Only the spaces of the ``both`` agent: four observation fields, (kappa index, n_u index)."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (4,), np.float32)
    action_space = gym.spaces.MultiDiscrete([21, 38])


def teacher(obs: np.ndarray) -> np.ndarray:
    """A teacher whose choice is a known function of the observation: kappa from the 'curvature ahead' (field 0) on the
    0.1 grid up to 1, a short UPH (5 nodes) where field 1 is negative, else 25."""
    kappa = np.clip(np.round((obs[:, 0] + 1.0) * 5.0), 0, 10).astype(np.int64)
    n_u = np.where(obs[:, 1] < 0.0, 4, 24)
    return np.stack([kappa, n_u], axis=1)


def test_cloning_reproduces_the_teacher_on_held_back_observations():
    rng = np.random.default_rng(3)
    obs = rng.uniform(-1, 1, (2000, 4)).astype(np.float32)
    train, held = obs[:1500], obs[1500:]
    model = PPO("MlpPolicy", DummyVecEnv([_Spaces]), seed=0, device="cpu", policy_kwargs={"net_arch": [64, 64]})
    before = (model.predict(held, deterministic=True)[0] == teacher(held)).all(axis=1).mean()
    loss = clone(model.policy, train, teacher(train), DaggerSettings(epochs=40, learning_rate=3e-3, batch_size=128), seed=1)
    got = model.predict(held, deterministic=True)[0]
    want = teacher(held)
    near_edge = np.abs(((held[:, 0] + 1.0) * 5.0) % 1.0 - 0.5) < 0.1  # kappa's rounding boundaries
    assert before < 0.05 and loss < 0.5
    assert (got[:, 1] == want[:, 1]).mean() > 0.98
    assert (got[~near_edge, 0] == want[~near_edge, 0]).mean() > 0.9


class _Stop(Exception):
    pass


def _run(folder, stop_after: int | None = None):
    """DAgger for 2 rounds of 2 short episodes on the oval with a two-pair grid, from ``folder``'s checkpoint if it
    has one; with ``stop_after``, stopped (as a kill would) after that many labelled intervals."""
    from asnmpc.experiments.config import compose_config
    from asnmpc.experiments.env_factory import build_env
    from asnmpc.rl.checkpoint import save_model_atomic
    from asnmpc.rl.oracle import Oracle, OracleSettings

    cfg, _ = compose_config(["controller=snmpc", "track=oval", "disturbance=paper", "controller.sigma_assumption=accurate",
                             "controller.mpc.N=12", "controller.mpc.n_u=8", "rl.time_limit_s=2.5", "sim.duration_s=5"])
    env = build_env(cfg)
    oracle = Oracle(env, OracleSettings(kappa=[0.0, 1.0], n_u=[5]), seed=0)
    last = folder / "checkpoints" / "last.zip"
    if last.is_file():
        model = PPO.load(str(last), env=DummyVecEnv([lambda: env]), device="cpu")
    else:
        torch.manual_seed(0)
        model = PPO("MlpPolicy", DummyVecEnv([lambda: env]), seed=0, device="cpu", policy_kwargs={"net_arch": [16, 16]})
        save_model_atomic(model, last, {"iteration": 0, "num_timesteps": 0})
    s = DaggerSettings(iterations=2, episodes=2, beta=1.0, decay=0.5, epochs=5, batch_size=4)
    if stop_after is not None:
        import asnmpc.rl.imitation as imitation

        count, original = [0], imitation.labelled_episode

        def stopping(*args, **kwargs):
            def tick():
                count[0] += 1
                if count[0] >= stop_after:
                    raise _Stop
            return original(*args[:4], args[4], on_interval=tick)

        imitation.labelled_episode = stopping
        try:
            with pytest.raises(_Stop):
                dagger(folder, env, model, oracle, s, seed=7, show=False)
        finally:
            imitation.labelled_episode = original
        return None
    return dagger(folder, env, model, oracle, s, seed=7, show=False)


def test_a_stopped_dagger_run_resumes_to_the_same_data_set_and_policy(tmp_path):
    """Stopped inside an episode of the second round: the first round's fit and the episodes before are kept, the rest
    is recorded again."""
    stop_after = 7
    (tmp_path / "a" / "checkpoints").mkdir(parents=True)
    (tmp_path / "b" / "checkpoints").mkdir(parents=True)
    whole = _run(tmp_path / "a")
    assert set(whole.iteration) == {0, 1} and set(whole.episode) == {0, 1}
    assert whole[whole.iteration == 0].by_oracle.all()  # round 0: beta 1, the oracle drives
    assert {"obs_0", "action_0", "action_1", "score_k0_n5", "score_k1_n5"} <= set(whole.columns)
    _run(tmp_path / "b", stop_after=stop_after)
    resumed = _run(tmp_path / "b")
    pd.testing.assert_frame_equal(resumed, whole)
    pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "b" / DATASET), pd.read_parquet(tmp_path / "a" / DATASET))
    a, b = (PPO.load(str(tmp_path / x / "policy.zip"), device="cpu").policy.state_dict() for x in "ab")
    assert all(torch.equal(a[k], b[k]) for k in a)
    shutil.rmtree(tmp_path / "b")


TINY_DAGGER = ["--track", "oval", "algo.iterations=2", "algo.episodes=1", "algo.epochs=3", "oracle.kappa=[0,1]", "oracle.n_u=[5]",
               "rl.time_limit_s=2.5", "sim.duration_s=5", "controller.mpc.N=12", "controller.mpc.n_u=8"]


@pytest.mark.parametrize("adapt", ["both", "kappa"])
def test_train_algo_dagger_runs_end_to_end_and_agents_status_reads_it(tmp_path, adapt):
    from cli_run import run_cli

    r = run_cli("train", "--algo", "dagger", "--adapt", adapt, *TINY_DAGGER, f"paths.runs_dir={tmp_path}")
    assert r.returncode == 0, r.stderr
    (folder,) = (tmp_path / "train").iterdir()
    data, fits = pd.read_parquet(folder / DATASET), pd.read_csv(folder / "dagger.csv")
    actions = sorted(c for c in data.columns if c.startswith("action_"))
    assert actions == (["action_0", "action_1"] if adapt == "both" else ["action_0"])
    assert set(data.action_0) <= {0, 10}  # kappa 0 or 1 (the grid), on the agent's 0.1 grid
    if adapt == "kappa":  # the fixed n_u (8) in every candidate; the policy is the kappa agent's
        assert sorted(c for c in data.columns if c.startswith("score_")) == ["score_k0_n8", "score_k1_n8"]
        assert PPO.load(str(folder / "policy.zip"), device="cpu").action_space == gym.spaces.Discrete(21)
    assert list(fits.iteration) == [0, 1] and fits.labels.iloc[-1] == len(data) and (folder / "policy.zip").is_file()
    rounds = [f"{n}.zip" for n in fits.labels]  # each fit's policy, by the labels it was fitted to
    assert sorted(p.name for p in (folder / "evaluated").iterdir()) == sorted([*rounds, "layout.json"])
    final, second = (PPO.load(str(path), device="cpu").policy.state_dict() for path in (folder / "policy.zip", folder / "evaluated" / rounds[1]))
    assert all(torch.equal(final[k], second[k]) for k in final)  # the last round's policy is the final one
    assert "DAgger: one row per fit" in r.stdout
    from asnmpc.experiments.agents import ship

    shipped = ship(folder, "il", tmp_path / "agents")  # a shipped DAgger agent keeps its run's record
    pd.testing.assert_frame_equal(pd.read_parquet(shipped / DATASET), data)
    for where in (folder, shipped):
        status = run_cli("agents", "status", str(where))
        assert status.returncode == 0, status.stderr
        assert "2 of 2" in status.stdout and "dagger" in status.stdout and f"{len(data)}" in status.stdout


@pytest.mark.parametrize("bad, needle", [(["algo.iterations=0"], "algo.iterations: expected >= 1"),
                                         (["algo.beta=1.5"], "algo.beta: expected a share in [0, 1]"),
                                         (["--adapt", "none"], "--algo dagger: the oracle chooses kappa, n_u or both"),
                                         (["oracle.n_u=[]"], "oracle.n_u")])
def test_bad_dagger_settings_are_one_line(tmp_path, bad, needle):
    from cli_run import run_cli

    r = run_cli("train", "--algo", "dagger", *TINY_DAGGER, *bad, f"paths.runs_dir={tmp_path}")
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 2 and len(lines) == 1 and needle in lines[0], r.stderr
    assert not (tmp_path / "train").exists()


def test_an_unknown_algorithm_is_one_line(tmp_path):
    from cli_run import run_cli

    r = run_cli("train", "--algo", "sac", f"paths.runs_dir={tmp_path}")
    assert r.returncode == 2 and "algo" in r.stderr and "Traceback" not in r.stderr
