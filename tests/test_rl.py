"""The RL environment and PPO training: checkers, actions, rewards, invariance, truncation, resume, layout."""

import dataclasses
import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pandas as pd
import pytest
import torch
from cli_run import run_cli

from asnmpc.errors import UserError
from asnmpc.experiments.config import compose_config
from asnmpc.experiments.env_factory import build_env, rl_overrides
from asnmpc.rl.policy import check_layout
from asnmpc.rl.spaces import ActionCodec
from asnmpc.sim.disturbance import SIGMA_W_KEYS
from asnmpc.track.track import Track

SHORT = ["rl.time_limit_s=12", "controller.mpc.N=12", "controller.mpc.n_u=8"]


def _env(*overrides):
    cfg, _ = compose_config(rl_overrides([*SHORT, *overrides]))
    return build_env(cfg)


def test_registered_env_passes_both_checkers():
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make("asnmpc/ASNMPC-v0", overrides=SHORT).unwrapped
    check_env(env, skip_render_check=True)
    sb3_check_env(env)


@pytest.mark.parametrize(
    "mode, action, expected",
    [("both", [0, 0], (0.0, 1)), ("both", [20, 37], (2.0, 38)), ("both", [4, 24], (0.4, 25)),
     ("kappa", 7, (0.7, 25)), ("uph", 9, (0.42, 10)), ("none", 0, (0.42, 25))],
)
def test_action_decoding(mode, action, expected):
    codec = ActionCodec(mode, 38, 0.42, 25)
    assert codec.decode(action) == pytest.approx(expected)
    assert codec.space.contains(np.asarray(action) if mode == "both" else action)


def test_action_spaces_by_mode():
    assert ActionCodec("both", 38, 0.42, 25).space == gym.spaces.MultiDiscrete([21, 38])
    assert ActionCodec("kappa", 38, 0.42, 25).space == gym.spaces.Discrete(21)
    assert ActionCodec("uph", 38, 0.42, 25).space == gym.spaces.Discrete(38)
    with pytest.raises(UserError, match="adapt.mode"):
        ActionCodec("all", 38, 0.42, 25)


@pytest.mark.parametrize("mode", ["both", "kappa", "uph", "none"])
@pytest.mark.parametrize("choose_estimate", [False, True])
def test_encoding_is_the_inverse_of_decoding(mode, choose_estimate):
    """Every action of the space decodes to a pair that encodes back to it; a pair that changes a kept value has none."""
    codec = ActionCodec(mode, 38, 0.42, 25, choose_estimate)
    rng = np.random.default_rng(1)
    for _ in range(50):
        action = np.array([rng.integers(n) for n in codec.nvec])
        if choose_estimate:
            action[-1] = 0  # encode chooses the assumption
        assert codec.space.contains(codec.encode(*codec.decode(action)))
        np.testing.assert_array_equal(codec.encode(*codec.decode(action)), action)
    if mode != "both":
        with pytest.raises(ValueError, match=f"adapt={mode} keeps kappa 0.42 and n_u 25"):
            codec.encode(0.42 if mode == "kappa" else 1.0, 30 if mode == "kappa" else 25)


@pytest.mark.parametrize("mode, nvec", [("both", [21, 38, 2]), ("kappa", [21, 2]), ("uph", [38, 2]), ("none", [1, 2])])
def test_the_choice_of_the_estimate_is_a_last_action_dimension_of_two(mode, nvec):
    """``choose_estimate`` appends a dimension of 2 to each mode's action: its last entry picks the estimate (1) or
    the assumption (0), the others decode as without it, and the logit offsets cover every logit."""
    codec, plain = ActionCodec(mode, 38, 0.42, 25, True), ActionCodec(mode, 38, 0.42, 25)
    assert codec.space == gym.spaces.MultiDiscrete(nvec)
    rng = np.random.default_rng(0)
    for _ in range(20):
        action = np.array([rng.integers(n) for n in nvec])
        assert codec.decode(action) == plain.decode(action[:-1] if len(nvec) > 2 else action[0])
        assert codec.estimate_chosen(action) == (action[-1] == 1)
        assert not plain.estimate_chosen(action[:-1])
    offsets = codec.logit_offsets(2.0)
    assert len(offsets) == sum(nvec) and list(offsets[-2:]) == [2.0, 0.0]


def test_reward_is_exp_of_max_lateral_deviation_without_trouble():
    env = _env("disturbance=none")
    env.reset(seed=0)
    obs, r, term, trunc, info = env.step(np.array([4, 10]))
    seg = env.loop.log(0, env.loop.k)  # the DataFrame, against the env's reading of the loop's own columns
    assert not info["infeasible"] and not info["violated"]
    assert info["max_abs_e_lat_m"] == np.abs(seg["e_lat"]).max()
    assert r == pytest.approx(np.exp(-np.abs(seg["e_lat"]).max() / 1.0))
    assert obs[5] == pytest.approx(np.float32(np.abs(seg["e_lat"]).max() / 2.0))


def test_reward_cases_from_the_interval(monkeypatch):
    env = _env("disturbance=none", "rl.truncate_on_infeasible=false")
    env.reset(seed=0)
    original = env.loop.series

    def patched(status=None, h=None):
        def series(name, a, b):
            col = original(name, a, b).copy()
            if name == "status" and status is not None:
                col[3] = status
            if name == "h" and h is not None:
                col[5] = h
            return col
        return series

    monkeypatch.setattr(env.loop, "series", patched(status="infeasible"))
    _, r, _, trunc, info = env.step(np.array([4, 10]))
    assert r == -1.0 and info["infeasible"] and not trunc
    monkeypatch.setattr(env.loop, "series", patched(h=1.5))
    _, r, _, _, info = env.step(np.array([4, 10]))
    assert r == 0.0 and info["violated"]
    monkeypatch.setattr(env.loop, "series", patched(status="qp_failure", h=1.5))
    _, r, _, _, _ = env.step(np.array([4, 10]))
    assert r == -1.0  # infeasibility outranks a violation
    env.settings.reward_violated = -0.5  # rl.reward_violated: a violated interval's reward instead of the paper's 0
    monkeypatch.setattr(env.loop, "series", patched(h=1.5))
    assert env.step(np.array([4, 10]))[1] == -0.5
    env.settings.reward_violated_mode = "add"  # the violated interval's tracking term still counts
    _, r, _, _, info = env.step(np.array([4, 10]))
    seg = env.loop.log(env.loop.k - env.n_switch, env.loop.k)
    assert info["violated"] and r == pytest.approx(np.exp(-np.abs(seg["e_lat"]).max() / 1.0) - 0.5)


def test_truncation_at_the_first_infeasible_interval(monkeypatch):
    env = _env("disturbance=none")
    env.reset(seed=0)
    original = env.loop.series

    def series(name, a, b):
        col = original(name, a, b).copy()
        if name == "status":
            col[0] = "nan"
        return col

    monkeypatch.setattr(env.loop, "series", series)
    _, r, term, trunc, _ = env.step(np.array([4, 10]))
    assert trunc and not term and r == -1.0


def test_observation_is_invariant_to_a_rigid_motion_of_the_map():
    env_a = _env("disturbance=none", "track=oval", "rl.random_start=false")
    env_b = _env("disturbance=none", "track=oval", "rl.random_start=false")
    t = env_a.track
    phi, shift = 1.1, np.array([350.0, -1200.0])
    c, s = np.cos(phi), np.sin(phi)
    moved = Track("oval_moved", c * t.x - s * t.y + shift[0], s * t.x + c * t.y + shift[1], t.v_ref, t.w_left, t.w_right)
    env_b.track = moved
    env_b.loop.set_track(moved)
    oa, _ = env_a.reset(seed=3)
    ob, _ = env_b.reset(seed=3)
    assert np.allclose(oa, ob, atol=1e-4)
    for action in ([3, 8], [10, 11]):
        oa, ra, *_ = env_a.step(np.array(action))
        ob, rb, *_ = env_b.step(np.array(action))
        assert np.allclose(oa, ob, atol=1e-3) and ra == pytest.approx(rb, abs=1e-6)


def _train(tmp_path, *args):
    return run_cli("train", "--n-envs", "1", *args, cwd=tmp_path)


TINY = ["ppo.n_steps=8", "ppo.batch_size=8", "ppo.n_epochs=1", "ppo.checkpoint_every=8", "ppo.eval_every=16", "ppo.eval_episodes=2",
        "ppo.eval_scenarios=[accurate,inaccurate-high]",  # the selection episodes under scenarios of their own
        "sim.duration_s=5", "rl.time_limit_s=3", "ppo.keep_evaluated=true", *SHORT[1:]]  # training episodes of 4 steps: 2 per rollout


@pytest.fixture(scope="module")
def tiny_training(tmp_path_factory):
    """A 16-step training of ``TINY``: its run folder (copy it before changing it) and its stdout."""
    root = tmp_path_factory.mktemp("tiny")
    r = _train(root, "--steps", "16", *TINY, f"paths.runs_dir={root}")
    assert r.returncode == 0, r.stderr
    (folder,) = (root / "train").iterdir()
    return folder, r.stdout


def _copy(run: Path, tmp_path) -> Path:
    import shutil

    return Path(shutil.copytree(run, tmp_path / "train" / run.name))


def test_short_training_writes_a_loadable_policy_and_resume_continues(tiny_training, tmp_path):
    from stable_baselines3 import PPO

    run, stdout = tiny_training
    folder = _copy(run, tmp_path)
    for f in ("policy.zip", "best.zip", "layout.json", "config.yaml", "meta.json", "checkpoints/last.zip", "eval.csv", "logs/progress.csv", "learning_curve.png"):
        assert (folder / f).is_file(), f
    assert json.loads((folder / "checkpoints" / "state.json").read_text())["num_timesteps"] == 16
    assert pd.read_csv(folder / "eval.csv")["num_timesteps"].tolist() == [0, 16]  # the starting policy first
    assert "not plateaued" in stdout and "--steps 100000" in stdout  # the stopping rule's verdict, far below its 100,000 steps
    episodes_before = pd.read_csv(folder / "monitor.monitor.csv", skiprows=1)
    r = _train(tmp_path, "--resume", str(folder), "--steps", "32")
    assert r.returncode == 0, r.stderr
    assert json.loads((folder / "checkpoints" / "state.json").read_text())["num_timesteps"] == 32
    progress = pd.read_csv(folder / "logs" / "progress.csv")
    assert progress["time/total_timesteps"].max() == 32
    assert pd.read_csv(folder / "eval.csv")["num_timesteps"].tolist() == [0, 16, 32]  # a resumed run does not start with one
    # ppo.keep_evaluated: every evaluated policy is kept by its step, the best among them the same policy as best.zip.
    assert sorted(int(f.stem) for f in (folder / "evaluated").glob("*.zip")) == [0, 16, 32]
    assert (folder / "evaluated" / "layout.json").read_text() == (folder / "layout.json").read_text()
    best_step = json.loads((folder / "eval.json").read_text())["num_timesteps"]
    kept, best = (PPO.load(folder / f, device="cpu").policy.state_dict() for f in (f"evaluated/{best_step}.zip", "best.zip"))
    assert all(torch.equal(kept[k], best[k]) for k in best)
    # The resumed run keeps the earlier logs: its episodes are appended, the earlier progress rows kept aside.
    episodes_after = pd.read_csv(folder / "monitor.monitor.csv", skiprows=1)
    assert len(episodes_before) > 0 and len(episodes_after) > len(episodes_before)
    pd.testing.assert_frame_equal(episodes_after.iloc[: len(episodes_before)], episodes_before)
    assert pd.read_csv(folder / "logs" / "progress.before-16.csv")["time/total_timesteps"].max() == 16
    from stable_baselines3 import PPO

    model = PPO.load(str(folder / "policy.zip"), device="cpu")
    assert model.num_timesteps == 32
    env = _env()
    check_layout(folder / "policy.zip", env.layout())
    obs, _ = env.reset(seed=0)
    action, _ = model.predict(obs, deterministic=True)
    assert env.action_space.contains(action)


def test_layout_mismatch_is_a_clear_error(tmp_path):
    env = _env()
    layout = env.layout()
    (tmp_path / "policy.zip").write_bytes(b"zip")
    (tmp_path / "layout.json").write_text(json.dumps({**layout, "action": {**layout["action"], "mode": "kappa", "nvec": [21]}}))
    with pytest.raises(UserError, match="layout mismatch in 'action'"):
        check_layout(tmp_path / "policy.zip", layout)
    (tmp_path / "layout.json").write_text(json.dumps({**layout, "observation": layout["observation"][:-3]}))
    with pytest.raises(UserError, match="observation"):
        check_layout(tmp_path / "policy.zip", layout)
    with pytest.raises(UserError, match="not found"):
        check_layout(tmp_path / "missing.zip", layout)


@pytest.mark.parametrize("controller", ["asnmpc", "asnmpc-kappa", "asnmpc-uph", "asnmpc-robust", "asnmpc-tracks"])
def test_each_shipped_agent_loads_into_its_evaluation_environment(controller):
    """Every controller that uses a shipped agent: its job config takes the agent's adapt mode, the policy
    passes the layout check, and its deterministic action at the start lies in the action space."""
    from asnmpc.experiments.controllers import CONTROLLERS
    from asnmpc.experiments.env_factory import evaluation_config
    from asnmpc.experiments.jobs import Job, job_config
    from asnmpc.rl.policy import load_policy

    (cfg, _), policy = job_config(Job(controller, "accurate", "monteblanco", 0), [])
    assert policy is not None and policy.parent.name == CONTROLLERS[controller][1]
    assert cfg.adapt.mode == json.loads((policy.parent / "layout.json").read_text())["action"]["mode"]
    env = build_env(evaluation_config(cfg))
    model = load_policy(policy, env.layout())
    obs, _ = env.reset(seed=0)
    action, _ = model.predict(obs, deterministic=True)
    assert env.action_space.contains(action)


def test_training_rounds_its_target_up_to_whole_rollouts_and_says_so(tmp_path):
    r = _train(tmp_path, "--steps", "12", *TINY, "ppo.eval_every=0", f"paths.runs_dir={tmp_path}")
    assert r.returncode == 0, r.stderr
    assert "training 16 steps: 12 rounded up to whole rollouts of 8 steps x 1 worker(s)" in r.stdout
    (folder,) = (tmp_path / "train").iterdir()
    assert json.loads((folder / "checkpoints" / "state.json").read_text())["num_timesteps"] == 16


@pytest.mark.parametrize("mode, kappa, n_u", [("both", 0.42, 8), ("kappa", 0.42, 8), ("uph", 0.3, 5)])
def test_the_untrained_policy_starts_at_the_fixed_values(mode, kappa, n_u):
    """With ``ppo.init_logit`` the untrained policy's most likely action is kappa and n_u of controller.mpc
    (kappa on the 0.1 grid), whatever the observation; without it, it is not."""
    from stable_baselines3 import PPO

    env = _env(f"adapt={mode}", f"controller.mpc.kappa={kappa}", f"controller.mpc.n_u={n_u}")
    model = PPO("MlpPolicy", env, seed=0, device="cpu")
    obs = [env.reset(seed=s)[0] for s in range(4)]
    plain = {env.codec.decode(model.predict(o, deterministic=True)[0]) for o in obs}
    with torch.no_grad():
        model.policy.action_net.bias += torch.as_tensor(env.codec.logit_offsets(3.0), dtype=torch.float32)
    picked = {env.codec.decode(model.predict(o, deterministic=True)[0]) for o in obs}
    assert picked == {(round(kappa, 1) if mode != "uph" else kappa, n_u)}
    assert plain != picked


def test_evaluation_scores_the_same_seeds_every_time(tmp_path):
    """Two evaluations of an unchanged policy give the same row; its violated intervals are those of the same
    episodes replayed by hand, the score is SelectionScore's sum of them, and the best is saved."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.vec_env import DummyVecEnv

    from asnmpc.experiments.env_factory import evaluation_config
    from asnmpc.rl.selection import SelectionScore, SeededEval

    # A tolerance below zero counts intervals with h > 0.8 as violated: on the synthetic layout, whose first corner
    # comes within the 6 s (the real line starts on its straight), some are, some are not.
    cfg, _ = compose_config(rl_overrides([*SHORT, "sim.duration_s=6", "sim.h_tolerance=-0.2", "track=monteblanco-synth"]))
    model = PPO("MlpPolicy", build_env(cfg), seed=0, device="cpu", n_steps=8, batch_size=8)
    model.set_logger(configure(str(tmp_path / "logs"), ["csv"]))
    weights = SelectionScore(early_stop_m=10.0, violated_interval_m=0.05, infeasible_interval_m=0.3)
    eval_cfg = evaluation_config(cfg)
    cb = SeededEval(DummyVecEnv([lambda: build_env(eval_cfg)] * 2), tmp_path, 1, 2, 5, weights)
    cb.init_callback(model)
    cb.on_step()
    cb.on_step()
    rows = pd.read_csv(tmp_path / "eval.csv")
    assert len(rows) == 2 and rows.iloc[0].equals(rows.iloc[1])
    r = rows.iloc[0]
    violated, returns = [], []
    for i in range(2):  # DummyVecEnv.seed(5) seeds its worker i with 5 + i
        env = build_env(eval_cfg)
        obs, _ = env.reset(seed=5 + i)
        count, total, done = 0, 0.0, False
        while not done:
            obs, reward, terminated, truncated, info = env.step(model.predict(obs, deterministic=True)[0])
            count, total, done = count + info["violated"], total + reward, terminated or truncated
        violated.append(count)
        returns.append(total)
    assert r.violated_intervals == pytest.approx(np.mean(violated)) and 0 < r.violated_intervals < 8
    assert r.eval_return == pytest.approx(np.mean(returns))
    by_return = SeededEval(DummyVecEnv([lambda: build_env(eval_cfg)] * 2), tmp_path / "by_return", 1, 2, 5, SelectionScore(by="return"))
    (tmp_path / "by_return").mkdir()
    by_return.init_callback(model)
    by_return.on_step()
    assert pd.read_csv(tmp_path / "by_return" / "eval.csv").iloc[0].score == pytest.approx(-np.mean(returns))
    assert r.score == pytest.approx(r.mean_max_abs_e_lat_m + 10.0 * r.early_stops / 2 + 0.05 * r.violated_intervals
                                    + 0.3 * r.infeasible_intervals) and r.mean_max_abs_e_lat_m > 0
    assert (tmp_path / "best.zip").is_file() and json.loads((tmp_path / "eval.json").read_text())["best_score"] == pytest.approx(r.score)


def test_evaluation_counts_each_episodes_intervals_on_its_own_worker(tmp_path):
    """Two workers' steps interleave: each episode gets its own max |e_lat|, interval counts and early stop,
    and an episode that starts again on a worker starts from zero."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    from asnmpc.rl.selection import SelectionScore, SeededEval

    cb = SeededEval(DummyVecEnv([lambda: gym.make("CartPole-v1")]), tmp_path, 1, 3, 0, SelectionScore())
    steps = [(0, 0.5, True, False, False, None), (1, 2.0, False, True, False, None), (0, 0.3, True, True, True, "duration"),
             (1, 1.0, True, False, True, "off_track"), (0, 0.2, False, False, True, "lap")]
    for i, e_lat, violated, infeasible, done, stop in steps:
        info = {"max_abs_e_lat_m": e_lat, "violated": violated, "infeasible": infeasible, "stop_reason": stop}
        cb._log_success_callback({"i": i, "info": info, "done": done}, {})
    expected = [[0.5, 0, 2, 1], [2.0, 1, 1, 1], [0.2, 0, 0, 0]]  # max |e_lat|, early, violated, infeasible
    np.testing.assert_allclose(np.array(cb._episodes), expected)
    assert SelectionScore(10.0, 0.1, 1.0)(*np.array(expected).T, 12.5) == pytest.approx(2.7 / 3 + 10 / 3 + 0.1 * 3 / 3 + 1.0 * 2 / 3)
    assert SelectionScore(10.0, 0.1, 1.0, by="return")(*np.array(expected).T, 12.5) == -12.5  # the weights do not enter


def test_an_older_evaluation_file_gains_the_interval_columns(tmp_path):
    """A training resumed from an older asnmpc's folder appends to eval.csv under the new header, the old rows' counts empty,
    with csv.writer's line endings throughout."""
    from asnmpc.rl.records import EVAL_COLUMNS, append_eval_row

    (tmp_path / "eval.csv").write_text("num_timesteps,eval_return,mean_max_abs_e_lat_m,early_stops,score\n0,20.5,1.4,0,1.4\n")
    append_eval_row(tmp_path / "eval.csv", [2000, 21.0, 1.3, 0, 2.0, 0.0, 1.4])
    rows = pd.read_csv(tmp_path / "eval.csv")
    assert list(rows.columns) == EVAL_COLUMNS and rows["num_timesteps"].tolist() == [0, 2000]
    assert rows["score"].tolist() == [1.4, 1.4] and rows["violated_intervals"].isna().tolist() == [True, False]
    assert all(ln.endswith(b"\r\n") for ln in (tmp_path / "eval.csv").read_bytes().splitlines(keepends=True))


def test_the_stopping_rule_against_its_definition_on_random_evaluations():
    """Plateaued means: at least ``min_steps``, and no evaluation in the last ``window`` of the steps scored lower than
    every one before it; ``steps_needed`` is the fewest steps at which that holds."""
    from asnmpc.rl.records import plateau

    rng = np.random.default_rng(3)
    for _ in range(300):
        n = int(rng.integers(1, 30))
        steps = np.sort(rng.choice(np.arange(0, 200_000, 2048), n, replace=False))
        evals = pd.DataFrame({"num_timesteps": steps, "score": rng.integers(0, 8, n) / 4})  # ties on purpose
        total, min_steps, window = int(steps[-1] + rng.integers(0, 9000)), int(rng.choice([0, 50_000, 100_000])), float(rng.choice([0.25, 0.5]))
        p = plateau(evals, total, min_steps, window)
        early, late = evals[evals.num_timesteps <= (1 - window) * total], evals[evals.num_timesteps > (1 - window) * total]
        expected = total >= min_steps and len(early) > 0 and (len(late) == 0 or early.score.min() <= late.score.min())
        assert p.plateaued == expected
        assert plateau(evals, p.steps_needed, min_steps, window).plateaued
        if p.steps_needed - 1 >= steps[-1]:
            assert not plateau(evals, p.steps_needed - 1, min_steps, window).plateaued


def test_the_status_of_a_training_names_its_best_and_where_to_go_on(tmp_path):
    tmp_path = tmp_path / ("a-long-run-folder-name-" * 8)  # the hint is longer than the 200 columns of a pipe's console
    (tmp_path / "checkpoints").mkdir(parents=True)
    (tmp_path / "checkpoints" / "state.json").write_text('{"num_timesteps": 120000}')
    rows = [[0, 10.0, 1.5, 0, 2.0, 0.0, 1.7], [40000, 12.0, 1.3, 0, 1.0, 0.0, 1.4], [100000, 12.0, 1.2, 0, 1.0, 0.0, 1.3]]
    pd.DataFrame(rows, columns=["num_timesteps", "eval_return", "mean_max_abs_e_lat_m", "early_stops", "violated_intervals",
                                "infeasible_intervals", "score"]).to_csv(tmp_path / "eval.csv", index=False)
    r = run_cli("agents", "status", str(tmp_path), timeout=120)
    assert r.returncode == 0, r.stderr
    # The best, at 100,000 steps, lies in the last quarter of 120,000: the rule holds from 133,334 steps on.
    assert "not plateaued" in r.stdout and "step 100,000 of 120,000" in r.stdout
    assert f"go on with asnmpc train --resume {tmp_path} --steps 133334\n" in r.stdout  # one line, to be copied whole
    from asnmpc.experiments.agents import plateau_verdict, training_status

    p, record = training_status(tmp_path, window=0.1)  # 100,000 is not in the last 10 % of 120,000 steps
    assert p.plateaued and record["checkpoint step"] == 120000 and record["best step"] == 100000
    assert plateau_verdict(tmp_path, p, 0.1).startswith("plateaued: ")
    assert record["best evaluation"] == "score 1.300 m" and "(score 1.300 m)" in plateau_verdict(tmp_path, p, 0.1)
    # A run whose own target reaches the steps the rule needs goes on to it with a plain --resume; a lower target is raised.
    p = training_status(tmp_path)[0]
    for target, hint in [(1_000_000, f"go on to its target of 1,000,000 steps with asnmpc train --resume {tmp_path}"),
                         (130_000, f"go on with asnmpc train --resume {tmp_path} --steps 133334")]:
        (tmp_path / "config.yaml").write_text(f"ppo:\n  total_steps: {target}\n")
        assert plateau_verdict(tmp_path, p).endswith(hint)
    # Selected by the return (ppo.eval_score=return), the scores are minus the mean return, and read as returns.
    (tmp_path / "config.yaml").write_text("ppo:\n  eval_score: return\n")
    evals = pd.read_csv(tmp_path / "eval.csv")
    evals.assign(score=-evals.eval_return).to_csv(tmp_path / "eval.csv", index=False)
    p, record = training_status(tmp_path, window=0.1)
    assert record["first evaluation"] == "mean return 10.000" and "(mean return 12.000)" in plateau_verdict(tmp_path, p, 0.1)


def test_the_mean_training_rate_counts_each_start_after_its_first_rollout(tmp_path):
    """Two starts in one file (the elapsed time falls) and one in an older file, each at its own known rate:
    the mean is their steps over their seconds, each start's first rollout (its set-up) left out."""
    from asnmpc.experiments.agents import training_status
    from asnmpc.rl.records import steps_per_hour

    def start(first_step, setup_s, rollouts, rollout_steps, s_per_rollout):
        steps = first_step + rollout_steps * np.arange(1, rollouts + 1)
        return pd.DataFrame({"time/total_timesteps": steps, "time/time_elapsed": setup_s + s_per_rollout * np.arange(1, rollouts + 1),
                             "time/fps": 0})

    logs = tmp_path / "logs"
    logs.mkdir()
    start(0, 50.0, 5, 1024, 100.0).to_csv(logs / "progress.before-5120.csv", index=False)
    pd.concat([start(5120, 90.0, 4, 1024, 50.0), start(9216, 10.0, 3, 1024, 25.0)]).to_csv(logs / "progress.csv", index=False)
    expected = (4 * 1024 + 3 * 1024 + 2 * 1024) / (4 * 100.0 + 3 * 50.0 + 2 * 25.0) * 3600.0
    files = sorted(logs.glob("progress*.csv"))
    assert steps_per_hour(files) == pytest.approx(expected)
    assert steps_per_hour([logs / "progress.before-5120.csv"]) == pytest.approx(1024 / 100.0 * 3600.0)
    start(0, 5.0, 1, 1024, 10.0).to_csv(tmp_path / "one.csv", index=False)
    assert steps_per_hour([tmp_path / "one.csv"]) is None  # one rollout: no rate without its set-up
    pd.DataFrame([[0, 0.0, 1.5, 0, 0.0, 0.0, 1.5]], columns=["num_timesteps", "eval_return", "mean_max_abs_e_lat_m", "early_stops",
                                                          "violated_intervals", "infeasible_intervals", "score"]).to_csv(tmp_path / "eval.csv", index=False)
    assert training_status(tmp_path)[1]["mean steps/h"] == round(expected)


def test_rewinding_the_logs_to_a_checkpoint_keeps_their_rows_up_to_it_and_their_line_endings(tmp_path):
    """A resume drops what was logged after its checkpoint; the rows it keeps are byte for byte those written."""
    from asnmpc.rl.checkpoint import rewind_logs
    from asnmpc.rl.records import MONITOR_HEADER_LINES, append_eval_row

    for n in (0, 2000, 4000):
        append_eval_row(tmp_path / "eval.csv", [n, 20.0, 1.3, 0, 2.0, 0.0, 1.5])
    monitor = ['#{"t_start": 0}\r\n', "r,l,t\r\n", "11.1,24,15.4\r\n", "12.5,30,31.0\r\n"]
    assert MONITOR_HEADER_LINES == 2
    (tmp_path / "monitor.monitor.csv").write_bytes("".join(monitor).encode())
    written = (tmp_path / "eval.csv").read_bytes()
    rewind_logs(tmp_path, {"num_timesteps": 2000, "monitor_rows": 1})
    kept = (tmp_path / "eval.csv").read_bytes()
    assert pd.read_csv(tmp_path / "eval.csv")["num_timesteps"].tolist() == [0, 2000] and written.startswith(kept)
    assert (tmp_path / "monitor.monitor.csv").read_bytes() == "".join(monitor[:3]).encode()


def test_episodes_on_random_and_named_tracks():
    """With rl.tracks the environment draws each episode's track; the same seed draws the same one."""
    env = _env("rl.tracks=[random,oval]")
    lengths = set()
    for seed in range(6):
        env.reset(seed=seed)
        lengths.add(round(env.track.length, 1))
        assert env.loop.track is env.track and env.loop.planner.track is env.track
    obs, r, *_ = env.step(env.action_space.sample())
    assert np.all(np.isfinite(obs)) and len(lengths) >= 3
    env.reset(seed=4)
    a = env.track.length
    env.reset(seed=4)
    assert env.track.length == a


def test_a_shipped_agent_folder_resumes_training(tiny_training, tmp_path):
    from asnmpc.experiments.agents import ship

    run = _copy(tiny_training[0], tmp_path)
    final = ship(run, "tiny-final", tmp_path / "agents", final=True)  # its final policy, not the selected one
    assert (final / "policy.zip").read_bytes() == (run / "policy.zip").read_bytes() != (run / "best.zip").read_bytes()
    assert json.loads((final / "agent.json").read_text())["policy"] == "policy.zip"
    r = _train(tmp_path, "--resume", str(final), "--steps", "24")  # it trains on as a final: its policy.zip moves on
    assert r.returncode == 0, r.stderr
    assert (final / "policy.zip").read_bytes() != (run / "policy.zip").read_bytes() and not (final / "final.zip").exists()
    agent = ship(run, "tiny", tmp_path / "agents")
    assert (agent / "policy.zip").read_bytes() == (run / "best.zip").read_bytes()
    assert (agent / "checkpoints" / "last.zip").is_file() and (agent / "layout.json").is_file()
    shipped = (agent / "policy.zip").read_bytes()
    r = _train(tmp_path, "--resume", str(agent), "--steps", "24")
    assert r.returncode == 0, r.stderr
    assert json.loads((agent / "checkpoints" / "state.json").read_text())["num_timesteps"] == 24
    # No evaluation between 16 and 24 steps found a better policy: the shipped one stays, the final is beside it.
    assert (agent / "policy.zip").read_bytes() == shipped and (agent / "final.zip").is_file() and not (agent / "best.zip").exists()


def test_shipping_a_kept_policy_names_the_files_a_resume_writes_beside_it(tiny_training, tmp_path):
    """``ship(step=N)`` ships ``evaluated/N.zip`` (what ``agents select`` ranks first). A resumed training saves under
    the names ``policy_files`` gives (the test above runs one), so its best and final policies go beside the shipped
    one, not over it. A step that was not kept, or both ``final`` and ``step``, is refused."""
    from asnmpc.errors import UserError
    from asnmpc.experiments.agents import policy_files, ship

    run = _copy(tiny_training[0], tmp_path)
    with pytest.raises(UserError, match=r"no kept policy evaluated/5.zip to ship \(kept steps: \[0, 16\]\)"):
        ship(run, "tiny-kept", tmp_path / "agents", step=5)
    with pytest.raises(UserError, match="--final and --step"):
        ship(run, "tiny-kept", tmp_path / "agents", final=True, step=0)
    assert not (tmp_path / "agents" / "tiny-kept").exists()
    agent = ship(run, "tiny-kept", tmp_path / "agents", step=0)  # the starting policy, neither the best nor the final
    kept = (run / "evaluated" / "0.zip").read_bytes()
    assert (agent / "policy.zip").read_bytes() == kept != (run / "policy.zip").read_bytes()
    assert json.loads((agent / "agent.json").read_text())["policy"] == "evaluated/0.zip"
    assert policy_files(agent) == ("best.zip", "final.zip")
    assert policy_files(ship(run, "tiny-best", tmp_path / "agents")) == ("policy.zip", "final.zip")
    assert policy_files(ship(run, "tiny-final", tmp_path / "agents", final=True)) == policy_files(run) == ("best.zip", "policy.zip")


@pytest.mark.parametrize("redraw", ["episode", "period"])
def test_training_under_wrong_assumptions_scales_the_true_sigmas(redraw):
    """With ``rl.assumption_factor`` the SNMPC (and the agent's observation) assume the true sigmas times
    log-uniform factors in the range: drawn per episode, or anew at each re-draw of the noise."""
    env = _env("rl.assumption_factor=[0.5,2.0]", f"rl.assumption_redraw={redraw}", "disturbance.period_s=0.5", "rl.random_start=false")
    factors = []
    for seed in (1, 2):
        env.reset(seed=seed)
        for _ in range(3):
            true = env.loop.noise.sigma_at(env.loop.k)
            f = env.mpc.sigma_w / np.array([true["v_lon"], true["v_lat"], true["psi_dot"]])
            factors.append(f)
            obs = env._observation()
            sigma_fields = [i for i, (name, _) in enumerate(env.fields) if name.startswith("sigma")]
            np.testing.assert_allclose(obs[sigma_fields] * env._scale[sigma_fields], env.mpc.sigma_w, rtol=1e-6)
            env.step(env.action_space.sample())
    factors = np.array(factors).reshape(2, 3, 3)
    assert np.all((factors >= 0.5 - 1e-12) & (factors <= 2.0 + 1e-12))
    assert not np.allclose(factors[0, 0], factors[1, 0])  # a new draw each episode
    steps_alike = np.allclose(factors[:, 0], factors[:, 2])
    assert steps_alike == (redraw == "episode")  # the 0.5 s periods re-draw within an episode's steps


def test_training_under_named_wrong_assumptions_mixes_them_with_the_factor():
    """With ``rl.assumption_scenarios`` a share of the draws (one per 0.5 s re-draw here) assume one of those
    scenarios' fixed sigma_w, the rest the true sigmas times the factor; share 0 and 1 give only one kind."""
    fixed = {(0.8, 0.35, 0.035), (1.5, 1.5, 0.12)}

    def kinds(share: float) -> list[str]:
        env = _env("rl.assumption_factor=[2,2]", "rl.assumption_redraw=period", "disturbance.period_s=0.5",
                   "rl.assumption_scenarios=[inaccurate,inaccurate-high]", f"rl.assumption_scenario_share={share}",
                   "rl.random_start=false")
        seen = []
        env.reset(seed=3)
        for _ in range(12):
            true = env.loop.noise.sigma_at(env.loop.k)
            assumed = tuple(float(v) for v in env.mpc.sigma_w)
            scaled = np.allclose(assumed, 2.0 * np.array([true["v_lon"], true["v_lat"], true["psi_dot"]]))
            seen.append("fixed" if assumed in fixed else "factor" if scaled else "neither")
            env.step(env.action_space.sample())
        return seen

    mixed = kinds(0.5)
    assert set(mixed) == {"fixed", "factor"}
    assert set(kinds(0.0)) == {"factor"} and set(kinds(1.0)) == {"fixed"}


class _FailsAtStep(gym.Wrapper):
    """An environment that raises on its ``k``-th step, as a worker that dies mid-rollout."""

    def __init__(self, env: gym.Env, k: int) -> None:
        super().__init__(env)
        self.k = k

    def step(self, action):
        self.k -= 1
        if self.k == 0:
            raise RuntimeError("worker died")
        return self.env.step(action)


def test_a_training_that_fails_stops_its_progress_bar(tmp_path):
    """A rich progress bar left running after an error is stopped at interpreter exit, where that can hang."""
    import threading

    from rich.live import _RefreshThread

    from asnmpc.experiments.train import ppo_kwargs
    from asnmpc.rl.ppo import train

    cfg, _ = compose_config(rl_overrides(TINY))
    with pytest.raises(RuntimeError, match="worker died"):
        train(tmp_path, lambda: _FailsAtStep(build_env(cfg), 6), 1, 32, ppo_kwargs(cfg), 0, 8, 0, show=True)
    assert json.loads((tmp_path / "checkpoints" / "state.json").read_text())["num_timesteps"] == 0  # it stopped in the first rollout
    # A stopped refresh thread ends within one refresh period (rich does not join it); one never stopped runs on.
    for thread in [t for t in threading.enumerate() if isinstance(t, _RefreshThread)]:
        thread.join(timeout=5.0)
        assert not thread.is_alive()


def test_a_training_can_start_from_a_shipped_agent(tmp_path):
    """``ppo.init_policy=both`` starts from the agent's weights: with a zero learning rate they stay its weights,
    and the starting policy, evaluated before the first step, stays the best as no later one beats it."""
    from stable_baselines3 import PPO

    from asnmpc.experiments.agents import shipped_policy

    quick = ["ppo.n_steps=8", "ppo.batch_size=8", "ppo.n_epochs=1", "sim.duration_s=5", "rl.time_limit_s=3"]
    r = _train(tmp_path, "--steps", "8", *quick, "ppo.eval_every=8", "ppo.eval_episodes=1", "ppo.learning_rate=0", "ppo.init_policy=both",
               f"paths.runs_dir={tmp_path}")
    assert r.returncode == 0, r.stderr
    (folder,) = (tmp_path / "train").iterdir()
    start = PPO.load(str(shipped_policy("both")), device="cpu").policy.state_dict()
    for policy in ("policy.zip", "best.zip"):
        after = PPO.load(str(folder / policy), device="cpu").policy.state_dict()
        assert start.keys() == after.keys()
        for key, val in start.items():
            assert torch.equal(after[key], val), (policy, key)
    scores = pd.read_csv(folder / "eval.csv")
    assert scores["num_timesteps"].tolist() == [0, 8] and scores["score"].nunique() == 1
    assert json.loads((folder / "eval.json").read_text())["num_timesteps"] == 0


def test_the_agent_observes_the_online_estimate_after_the_assumption_until_it_is_ready():
    """``rl.observe_estimate``: three entries after the reference; the SNMPC's assumption until the estimator is
    ready (1 s), then the estimate, which after 6 s under the paper noise (one 30 s period, a 4 s window) is
    within 30 % of the true sigmas while the assumption is off by a factor of 2."""
    env = _env("estimator=innovation", "rl.observe_estimate=true", "rl.assumption_factor=[2,2]", "rl.random_start=false")
    plain = _env("rl.random_start=false")
    obs, _ = env.reset(seed=3)
    assert len(obs) == len(plain.reset(seed=3)[0]) + 3
    assert [name for name, _ in env.fields[-3:]] == ["est_sigma_v_lon_mps", "est_sigma_v_lat_mps", "est_sigma_psi_dot_radps"]
    np.testing.assert_allclose(obs[-3:] * env._scale[-3:], env.mpc.sigma_w, rtol=1e-6)
    while env.loop.k * env.loop.cfg.dt < 6.0:
        obs, *_ = env.step(env.action_space.sample())
    true = env.loop.noise.sigma_at(env.loop.k)
    true = np.array([true["v_lon"], true["v_lat"], true["psi_dot"]])
    np.testing.assert_allclose(env.mpc.sigma_w, 2 * true, rtol=1e-9)
    np.testing.assert_allclose(obs[-3:] * env._scale[-3:], true, rtol=0.3)
    with pytest.raises(UserError, match="rl.observe_estimate: .* needs estimator=innovation"):
        _env("rl.observe_estimate=true")


def test_the_agent_chooses_what_the_snmpc_assumes_and_always_sees_the_assumption():
    """``rl.choose_estimate`` under a fixed wrong assumption (inaccurate-high): in an interval whose action picks the
    estimate the SNMPC assumes the estimate at every step (read at each call), in one that picks the assumption it
    assumes the scenario's sigma_w; the observation's sigma fields hold the assumption either way, its last three the
    estimate. Without the estimate observed the option is refused."""
    env = _env("scenario=inaccurate-high", "estimator=innovation", "rl.observe_estimate=true", "rl.choose_estimate=true",
               "rl.random_start=false")
    fixed = np.array([1.5, 1.5, 0.12])
    obs, _ = env.reset(seed=2)
    est = env.loop.sigma_estimator
    calls = []  # at each SNMPC call: what it assumes, and the estimate (NaN while not ready)
    env.mpc.step = _recording(env.mpc.step, lambda: calls.append(
        (env.mpc.sigma_w.copy(), np.array([est.sigma()[k] for k in SIGMA_W_KEYS]) if est.ready else np.full(3, np.nan))))
    for i in range(8):
        n0 = len(calls)
        obs, _, _, _, info = env.step(np.array([4, 7, i % 2]))
        assumed, estimate = (np.array(c) for c in zip(*calls[n0:]))
        assert info["estimate_chosen"] == bool(i % 2)
        on_estimate = ~np.isnan(estimate[:, 0]) if i % 2 else np.zeros(len(assumed), bool)
        np.testing.assert_allclose(assumed[on_estimate], estimate[on_estimate], rtol=1e-12)
        np.testing.assert_array_equal(assumed[~on_estimate], np.tile(fixed, ((~on_estimate).sum(), 1)))
        np.testing.assert_allclose(obs[9:12] * env._scale[9:12], fixed, rtol=1e-6)
        seen = [est.sigma()[k] for k in SIGMA_W_KEYS] if est.ready else fixed
        np.testing.assert_allclose(obs[-3:] * env._scale[-3:], seen, rtol=1e-6)
    assert on_estimate.all() and np.all(estimate < fixed)  # the last interval: on the estimate, which is below the assumption
    with pytest.raises(UserError, match="rl.choose_estimate: .* needs rl.observe_estimate=true"):
        _env("estimator=innovation", "rl.choose_estimate=true")


def _recording(step, record):
    def recorded(*args):
        record()
        return step(*args)

    return recorded


def test_a_policy_widened_for_appended_inputs_acts_and_values_as_before():
    """Over random observations and random appended entries, the widened ``both`` agent has the logits and the
    value of the original on the original entries; a layout that changes the original fields is refused."""
    from stable_baselines3 import PPO

    from asnmpc.experiments.agents import shipped_policy
    from asnmpc.experiments.train import initial_policy

    env = _env("estimator=innovation", "rl.observe_estimate=true", "controller.mpc.N=38", "controller.mpc.n_u=25")
    wide = PPO("MlpPolicy", env, policy_kwargs={"net_arch": [64, 64]}, device="cpu")
    wide.policy.load_state_dict(initial_policy("both", env.layout(), [64, 64]))
    original = PPO.load(str(shipped_policy("both")), device="cpu")
    x = torch.as_tensor(np.random.default_rng(0).normal(size=(64, env.observation_space.shape[0])), dtype=torch.float32)
    with torch.no_grad():
        for a, b in zip(wide.policy.get_distribution(x).distribution, original.policy.get_distribution(x[:, :-3]).distribution):
            torch.testing.assert_close(a.logits, b.logits, rtol=0, atol=1e-5)
        torch.testing.assert_close(wide.policy.predict_values(x), original.policy.predict_values(x[:, :-3]), rtol=0, atol=1e-5)
    layout = env.layout()
    layout["observation"] = [{**layout["observation"][0], "scale": 1.0}, *layout["observation"][1:]]
    with pytest.raises(UserError, match="layout mismatch in 'observation'"):
        initial_policy("both", layout, [64, 64])


def test_a_policy_widened_for_the_choice_of_the_estimate_starts_it_even_and_acts_as_before():
    """Started from ``both`` with ``rl.choose_estimate``, the policy has ``both``'s kappa and n_u logits and value
    over random observations, and an even choice of the estimate; only a training (``appended``) may widen the action."""
    from stable_baselines3 import PPO

    from asnmpc.experiments.agents import shipped_policy
    from asnmpc.experiments.train import initial_policy

    env = _env("estimator=innovation", "rl.observe_estimate=true", "rl.choose_estimate=true", "controller.mpc.N=38", "controller.mpc.n_u=25")
    wide = PPO("MlpPolicy", env, policy_kwargs={"net_arch": [64, 64]}, device="cpu")
    wide.policy.load_state_dict(initial_policy("both", env.layout(), [64, 64]))
    original = PPO.load(str(shipped_policy("both")), device="cpu")
    x = torch.as_tensor(np.random.default_rng(1).normal(size=(64, env.observation_space.shape[0])), dtype=torch.float32)
    with torch.no_grad():
        *kept, choice = wide.policy.get_distribution(x).distribution
        for a, b in zip(kept, original.policy.get_distribution(x[:, :-3]).distribution, strict=True):
            torch.testing.assert_close(a.logits, b.logits, rtol=0, atol=1e-5)
        torch.testing.assert_close(choice.probs, torch.full((64, 2), 0.5))
        torch.testing.assert_close(wide.policy.predict_values(x), original.policy.predict_values(x[:, :-3]), rtol=0, atol=1e-5)
    with pytest.raises(UserError, match="layout mismatch in 'action'"):
        check_layout(shipped_policy("both"), env.layout(), appended=False)


def test_an_evaluation_of_an_agent_that_observes_the_estimate_runs_the_estimator(tmp_path):
    """The job of a policy whose layout has the estimate builds the environment that gives it, and its layout check passes."""
    import shutil

    from asnmpc.experiments.agents import shipped_policy
    from asnmpc.experiments.env_factory import evaluation_config
    from asnmpc.experiments.jobs import Job, job_config
    from asnmpc.rl.policy import write_layout

    layout = _env("estimator=innovation", "rl.observe_estimate=true", "controller.mpc.N=38", "controller.mpc.n_u=25").layout()
    write_layout(tmp_path, layout)
    shutil.copy(shipped_policy("both"), tmp_path / "policy.zip")
    (cfg, _), policy = job_config(Job("asnmpc", "accurate", "monteblanco", 0, str(tmp_path / "policy.zip")), [])
    assert cfg.rl.observe_estimate and cfg.estimator.name == "innovation" and not cfg.rl.choose_estimate
    check_layout(policy, build_env(evaluation_config(cfg)).layout())
    write_layout(tmp_path, _env("estimator=innovation", "rl.observe_estimate=true", "rl.choose_estimate=true", "controller.mpc.N=38",
                                "controller.mpc.n_u=25").layout())
    (cfg, _), _ = job_config(Job("asnmpc", "inaccurate", "monteblanco", 0, str(tmp_path / "policy.zip")), [])
    assert cfg.rl.choose_estimate and cfg.controller.sigma_assumption == "fixed"


def test_a_policy_trained_around_other_static_values_runs_with_them(tmp_path):
    """A policy whose layout holds kappa 0, n_u 5 (its training's controller.mpc) gets those values in its job, and
    passes the layout check, while sSNMPC in the same evaluation keeps its own; a base override of either stays."""
    import shutil

    from asnmpc.experiments.agents import shipped_policy
    from asnmpc.experiments.env_factory import evaluation_config
    from asnmpc.experiments.jobs import Job, job_config
    from asnmpc.rl.policy import write_layout

    write_layout(tmp_path, _env("controller.mpc.N=38", "controller.mpc.kappa=0", "controller.mpc.n_u=5").layout())
    shutil.copy(shipped_policy("both"), tmp_path / "policy.zip")
    (cfg, _), policy = job_config(Job("asnmpc", "accurate", "monteblanco", 0, str(tmp_path / "policy.zip")), [])
    assert (cfg.controller.mpc.kappa, cfg.controller.mpc.n_u) == (0.0, 5)
    check_layout(policy, build_env(evaluation_config(cfg)).layout())
    (static, _), _ = job_config(Job("ssnmpc", "accurate", "monteblanco", 0), [])
    assert (static.controller.mpc.kappa, static.controller.mpc.n_u) == (0.42, 25)
    (cfg, _), policy = job_config(Job("asnmpc", "accurate", "monteblanco", 0, str(tmp_path / "policy.zip")), ["controller.mpc.n_u=15"])
    assert (cfg.controller.mpc.kappa, cfg.controller.mpc.n_u) == (0.0, 15)
    with pytest.raises(UserError, match="layout mismatch in 'action'"):
        check_layout(policy, build_env(evaluation_config(cfg)).layout())


@pytest.mark.parametrize("name", ["accurate", "inaccurate", "inaccurate-high", "feasibility", "nominal"])
def test_a_scenario_applied_to_a_config_is_the_config_composed_with_it(name):
    """``with_scenario`` on a composed config gives, field for field, the config that Hydra composes with the
    scenario (its noise preset, the SNMPC's assumption and name)."""
    from asnmpc.experiments.scenarios import with_scenario

    base = ["controller=snmpc", "controller.mpc.kappa=0.3", "track.name=oval", "seed=3"]
    plain, _ = compose_config(base)
    composed, _ = compose_config([*base, f"scenario={name}"])
    assert with_scenario(plain, name) == composed
    assert composed != plain


def test_selection_episodes_take_the_scenarios_in_turn():
    """With ``ppo.eval_scenarios`` each selection episode runs under its scenario (noise, fixed assumption),
    cycling through the list, without the training's assumption factor; without it every episode has the
    training's own evaluation config."""
    from asnmpc.experiments.env_factory import evaluation_config
    from asnmpc.experiments.scenarios import with_scenario
    from asnmpc.experiments.train import evaluation_configs

    robust = rl_overrides(["rl.assumption_factor=[0.25,3]", "rl.assumption_scenarios=[inaccurate]", "ppo.eval_episodes=5"])
    cfg, _ = compose_config([*robust, "ppo.eval_scenarios=[inaccurate,inaccurate-low]"])
    cfgs = evaluation_configs(cfg)
    assert [c.scenario for c in cfgs] == ["inaccurate", "inaccurate-low", "inaccurate", "inaccurate-low", "inaccurate"]
    assert [c.controller.mpc.sigma_w for c in cfgs[:2]] == [[0.8, 0.35, 0.035], [0.25, 0.25, 0.02]]
    assert all(c.controller.sigma_assumption == "fixed" and c.rl.assumption_factor == c.rl.assumption_scenarios == [] for c in cfgs)
    assert all(c.rl == dataclasses.replace(evaluation_config(cfg).rl, assumption_factor=[], assumption_scenarios=[]) for c in cfgs)
    assert cfgs[0] == with_scenario(dataclasses.replace(evaluation_config(cfg), rl=cfgs[0].rl), "inaccurate")
    plain, _ = compose_config(robust)
    assert evaluation_configs(plain) == [evaluation_config(plain)] * 5


@pytest.mark.parametrize("start_s, span, reached", [(795.0, (800.0, 840.0), True), (830.0, (800.0, 840.0), True),
                                                    (845.0, (800.0, 840.0), False), (300.0, (800.0, 840.0), False),
                                                    (-3.0, (0.0, 20.0), True)])
def test_a_kappa_schedule_sets_kappa_where_the_interval_reaches_its_span(start_s, span, reached):
    env = _env("disturbance=none", "track=monteblanco-synth", "kappa_schedule=monteblanco-synth-exits", f"rl.kappa_schedule.spans=[[{span[0]},{span[1]}]]")
    lap = env.track.length
    env.reset(seed=0, options={"start_s": start_s % lap})
    _, _, _, _, info = env.step(np.array([4, 7]))
    driven = env.loop.log(0, env.loop.k)
    # the stretch driven in the interval, unwrapped across the lap's end, against the span (here and one lap on)
    s = np.unwrap(driven["s"].to_numpy(), period=lap)
    overlaps = any(s.min() < b + k * lap and s.max() >= a + k * lap for a, b in [span] for k in (0, 1))
    assert overlaps == reached
    assert info["kappa"] == (0.6 if reached else 0.4)
    assert (driven["kappa"] == info["kappa"]).all()
