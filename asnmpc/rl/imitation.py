"""Imitation of the oracle (DAgger): the policy drives, the oracle labels every interval it visits with its best
(kappa, n_u) from the same loop state, the labels are added to one data set, and the policy is fitted to all of it by
behaviour cloning (the log-likelihood of the oracle's action under the policy's own action distribution).

The policy is SB3's PPO ``MlpPolicy`` with the layout of its environment (``adapt=both``, ``kappa`` or ``uph``), so
``eval``, ``ablate`` and a PPO fine-tuning (``ppo.init_policy``) take it as they take a PPO agent. torch and Stable-Baselines3 are imported where
they are used, so that the config schema, which holds ``DaggerSettings``, stays light. Everything random is seeded by the run's seed, the
round and the episode, and the data set and the policy are saved after every episode and every fit, so a killed run
resumes to the data set and the policy of the run that was never stopped.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np
import pandas as pd
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

from asnmpc.atomic import write_atomic, write_text_atomic
from asnmpc.errors import read_json
from asnmpc.rl.env import AsnmpcEnv
from asnmpc.rl.oracle import Oracle
from asnmpc.rl.records import DATASET, FITS, PROGRESS


@dataclass
class DaggerSettings:
    """DAgger's schedule: ``iterations`` rounds of ``episodes`` labelled episodes each; in round i an interval is driven
    by the oracle's choice with probability ``beta * decay**i`` (else by the policy); each fit runs ``epochs`` passes of
    Adam (``learning_rate``) over minibatches of ``batch_size`` labels."""

    iterations: int = 4
    episodes: int = 2
    beta: float = 1.0
    decay: float = 0.5
    epochs: int = 50
    batch_size: int = 64
    learning_rate: float = 1e-3

    def share(self, iteration: int) -> float:
        """The share of round ``iteration``'s intervals driven by the oracle's choice."""
        return self.beta * self.decay**iteration


def clone(policy, obs: np.ndarray, actions: np.ndarray, s: DaggerSettings, seed: int) -> float:
    """Fit ``policy`` (an SB3 ``ActorCriticPolicy``) to ``actions`` (discrete indices, one row per observation) by
    maximising their log-likelihood; returns the last epoch's mean negative log-likelihood (nats per label). It runs on
    one torch thread: the network is small, and a second thread only waits (40 epochs of 1,500 labels took 2.3 s on one
    thread and 5.7 s on two here, beside two busy processes)."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        torch.manual_seed(seed)
        rng = np.random.default_rng(seed)
        opt = torch.optim.Adam(policy.parameters(), lr=s.learning_rate)
        x = torch.as_tensor(np.array(obs, dtype=np.float32))
        y = torch.as_tensor(np.array(actions, dtype=np.int64))
        if isinstance(policy.action_space, gym.spaces.Discrete):  # one action dimension (adapt=kappa or uph)
            y = y[:, 0]
        policy.set_training_mode(True)
        loss_sum = 0.0
        for _ in range(s.epochs):
            loss_sum = 0.0
            for batch in np.array_split(rng.permutation(len(x)), max(1, int(np.ceil(len(x) / s.batch_size)))):
                nll = -policy.get_distribution(x[batch]).log_prob(y[batch]).mean()
                opt.zero_grad()
                nll.backward()
                opt.step()
                loss_sum += float(nll.detach()) * len(batch)
        policy.set_training_mode(False)
        return loss_sum / len(x)
    finally:
        torch.set_num_threads(threads)


def labelled_episode(env: AsnmpcEnv, oracle: Oracle, act: Callable[[np.ndarray], np.ndarray], share: float, seed: int,
                     on_interval: Callable[[], None] = lambda: None) -> pd.DataFrame:
    """One episode from ``seed``: at each interval the oracle's choice and every candidate's score are recorded with the
    observation, and the oracle's choice (with probability ``share``) or ``act(obs)`` drives the interval."""
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed, options={"noise_seed": seed})
    rows, done = [], False
    while not done:
        label, scores = oracle.choose()
        by_oracle = bool(rng.random() < share)
        row = {"step": len(rows), "by_oracle": by_oracle, **{f"obs_{i}": float(v) for i, v in enumerate(obs)},
               **{f"action_{i}": int(v) for i, v in enumerate(np.atleast_1d(label))},
               **{f"score_k{kappa:g}_n{n_u}": score for kappa, n_u, score in scores}}
        rows.append(row)
        obs, _, terminated, truncated, _ = env.step(label if by_oracle else act(obs))
        done = terminated or truncated
        on_interval()
    return pd.DataFrame(rows)


def observations(data: pd.DataFrame) -> np.ndarray:
    return data[[c for c in data.columns if c.startswith("obs_")]].to_numpy(np.float32)


def labels(data: pd.DataFrame) -> np.ndarray:
    return data[[c for c in data.columns if c.startswith("action_")]].to_numpy(np.int64)


def write_dataset(path: Path, data: pd.DataFrame) -> None:
    write_atomic(path, lambda p: data.to_parquet(p, index=False))


def read_position(folder: Path) -> tuple[int, int]:
    """(round, episodes of it done) where a stopped run goes on: the later of the checkpoint's round start
    (``checkpoints/last.zip``) and the episodes recorded since (``checkpoints/dagger.json``)."""
    from asnmpc.rl.checkpoint import read_resume_state

    last = read_resume_state(folder / "checkpoints" / "last.zip") or {}
    at = (int(last.get("iteration", 0)), 0)
    if (folder / PROGRESS).is_file():
        done = read_json(folder / PROGRESS, "iteration")
        at = max(at, (int(done["iteration"]), int(done["episode"])))
    return at


def dagger(folder: Path, env: AsnmpcEnv, model, oracle: Oracle, s: DaggerSettings, seed: int, show: bool = True) -> pd.DataFrame:
    """Run (or go on with) DAgger in ``folder`` for ``model`` (saved with its round in ``checkpoints/last.zip``) on
    ``env``, labelled by ``oracle``; writes the data set (``dataset.parquet``), a row per fit (``dagger.csv``: labels,
    the fit's loss and the share of labels the policy reproduces), the policy after each fit (``evaluated/<labels>.zip``,
    as PPO keeps its evaluated ones, so that ``agents select`` judges the rounds) and ``policy.zip``. Returns the data set."""
    from asnmpc.rl.checkpoint import episode_seed, save_model_atomic, save_policy_atomic, write_state
    from asnmpc.rl.selection import EVALUATED_DIR

    iteration, episode = read_position(folder)
    data = pd.read_parquet(folder / DATASET) if (folder / DATASET).is_file() else pd.DataFrame()
    if len(data):  # what a stopped run recorded after its last saved position is recorded again
        data = data[(data.iteration < iteration) | ((data.iteration == iteration) & (data.episode < episode))]
    fits = pd.read_csv(folder / FITS) if (folder / FITS).is_file() else pd.DataFrame()
    fits = fits[fits.iteration < iteration] if len(fits) else fits
    cols = (TextColumn("DAgger episodes"), BarColumn(), MofNCompleteColumn(), TextColumn("{task.fields[rate]}"),
            TimeElapsedColumn(), TextColumn("left"), TimeRemainingColumn())
    t0, intervals = time.perf_counter(), 0
    with Progress(*cols, disable=not show) as bar:
        task = bar.add_task("episodes", total=s.iterations * s.episodes, completed=iteration * s.episodes + episode, rate="")

        def tick() -> None:
            nonlocal intervals
            intervals += 1
            bar.update(task, rate=f"{intervals / (time.perf_counter() - t0):.2f} intervals/s")

        for it in range(iteration, s.iterations):
            for ep in range(episode if it == iteration else 0, s.episodes):
                act = lambda obs: model.predict(obs, deterministic=True)[0]  # noqa: E731
                part = labelled_episode(env, oracle, act, s.share(it), episode_seed(seed, it * s.episodes + ep), tick)
                data = pd.concat([data, part.assign(iteration=it, episode=ep)], ignore_index=True)
                write_dataset(folder / DATASET, data)
                write_text_atomic(folder / PROGRESS, json.dumps({"iteration": it, "episode": ep + 1}))
                write_state(folder, len(data))
                bar.advance(task)
            x, y = observations(data), labels(data)
            loss = clone(model.policy, x, y, s, seed + it)
            agree = float((np.asarray(model.predict(x, deterministic=True)[0]).reshape(len(x), -1) == y).all(axis=1).mean())
            fits = pd.concat([fits, pd.DataFrame([{"iteration": it, "labels": len(data), "oracle_share": s.share(it),
                                                   "loss_nats": loss, "agreement": agree}])], ignore_index=True)
            write_atomic(folder / FITS, lambda p: fits.to_csv(p, index=False))
            save_policy_atomic(model, folder / EVALUATED_DIR / f"{len(data)}.zip")
            save_model_atomic(model, folder / "checkpoints" / "last.zip", {"iteration": it + 1, "num_timesteps": len(data)})
    save_policy_atomic(model, folder / "policy.zip")
    return data
