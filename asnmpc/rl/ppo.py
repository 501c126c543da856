"""PPO training of the look-ahead agent (Stable-Baselines3) with progress, checkpoints and resume.

Policy network: SB3's MlpPolicy, two tanh layers (``ppo.net_arch``, default 64 x 64) for the policy and
the value function, on the normalised observation. SB3's own callbacks do the bookkeeping: a checkpoint
(``checkpoints/last.zip``, written atomically every ``ppo.checkpoint_every`` steps; ``resume`` continues
from it with the same step counter), an evaluation on fixed seeds every ``ppo.eval_every`` steps (the best
is ``best.zip``) and the progress bar.
"""

from __future__ import annotations

import csv
import json
import os
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback, EvalCallback
from stable_baselines3.common.logger import configure
from stable_baselines3.common.monitor import ResultsWriter
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecMonitor

from asnmpc.atomic import write_atomic, write_text_atomic
from asnmpc.threads import single_thread

EnvFactory = Callable[[], object]


def save_model_atomic(model: PPO, path: Path) -> None:
    """Save the model (a zip) so that ``path`` is always a whole file."""

    def write(tmp: Path) -> None:
        with open(tmp, "wb") as f:
            model.save(f)

    write_atomic(path, write)


class AtomicCheckpoint(CheckpointCallback):
    """SB3's checkpoint callback keeping one resumable checkpoint, ``checkpoints/last.zip`` (policy and
    optimizer state), written atomically every ``save_freq`` calls, with the step counter in ``state.json``."""

    def __init__(self, folder: Path, save_freq: int) -> None:
        super().__init__(save_freq=save_freq, save_path=str(folder / "checkpoints"), name_prefix="last")
        self.folder = folder

    def _on_step(self) -> bool:
        if self.n_calls % self.save_freq == 0:
            self.save()
        return True

    def save(self) -> None:
        save_model_atomic(self.model, self.folder / "checkpoints" / "last.zip")
        write_text_atomic(self.folder / "checkpoints" / "state.json", json.dumps({"num_timesteps": int(self.model.num_timesteps)}))


class SeededEval(EvalCallback):
    """SB3's evaluation callback, run on the same seeds at every evaluation so that the results compare.

    Each evaluation plays ``n_episodes`` deterministic episodes (in parallel when ``eval_env`` has several
    workers) and scores the policy by the mean over episodes of the max |e_lat| (m), plus
    ``early_stop_penalty_m`` for an episode that ended before its time (off the track, a NaN). A row goes
    to ``eval.csv``; a new lowest score is saved atomically as ``best.zip`` and kept in ``eval.json``, so
    the best survives a resume. One episode's return picked worse policies: max |e_lat| varies a lot by seed.
    """

    def __init__(self, eval_env, folder: Path, eval_freq: int, n_episodes: int, seed: int, early_stop_penalty_m: float) -> None:
        super().__init__(eval_env, n_eval_episodes=n_episodes, eval_freq=eval_freq, deterministic=True, warn=False, verbose=0)
        self.folder, self.seed, self.penalty = folder, seed, early_stop_penalty_m
        state = folder / "eval.json"
        self.best_score = float(json.loads(state.read_text())["best_score"]) if state.is_file() else float("inf")
        self._running: dict[int, float] = {}
        self._episodes: list[tuple[float, bool]] = []

    def _log_success_callback(self, locals_: dict, globals_: dict) -> None:
        """Called by ``evaluate_policy`` after every step of every evaluation worker ``i``."""
        super()._log_success_callback(locals_, globals_)
        i, info = locals_["i"], locals_["info"]
        self._running[i] = max(self._running.get(i, 0.0), float(info.get("max_abs_e_lat_m", 0.0)))
        if locals_["done"]:
            self._episodes.append((self._running.pop(i), info.get("stop_reason") not in (None, "duration", "lap")))

    def _on_step(self) -> bool:
        due = self.eval_freq > 0 and self.n_calls % self.eval_freq == 0
        if due:
            self.eval_env.seed(self.seed)
            self._running, self._episodes = {}, []
        keep_going = super()._on_step()
        if due:
            n = int(self.num_timesteps)
            e_lat = np.array([e for e, _ in self._episodes])
            early = int(sum(s for _, s in self._episodes))
            score = float(np.mean(e_lat) + self.penalty * early / max(len(e_lat), 1))
            new = not (self.folder / "eval.csv").is_file()
            with open(self.folder / "eval.csv", "a", newline="") as f:
                w = csv.writer(f)
                if new:
                    w.writerow(["num_timesteps", "eval_return", "mean_max_abs_e_lat_m", "early_stops", "score"])
                w.writerow([n, float(self.last_mean_reward), float(np.mean(e_lat)), early, score])
            if score < self.best_score:
                self.best_score = score
                save_model_atomic(self.model, self.folder / "best.zip")
                write_text_atomic(self.folder / "eval.json", json.dumps({"best_score": score, "num_timesteps": n}))
        return keep_going


def train(folder: Path, make_env: EnvFactory, n_envs: int, total_steps: int, ppo_kwargs: dict, seed: int,
          checkpoint_every: int, eval_every: int, make_eval_env: EnvFactory | None = None, eval_episodes: int = 1,
          eval_seed: int = 12345, resume: bool = False, show: bool = True, init_logits: np.ndarray | None = None,
          early_stop_penalty_m: float = 10.0) -> PPO:
    """Train (or continue) PPO in ``folder``; returns the model, saved as ``policy.zip`` at the end.

    ``init_logits`` is added to the bias of a new policy's action head (see ``ActionCodec.logit_offsets``).
    ``checkpoint_every`` and ``eval_every`` count environment steps over all ``n_envs`` workers; an
    evaluation runs ``eval_episodes`` deterministic episodes of ``make_eval_env``, one worker each, from
    ``eval_seed`` (see ``SeededEval``).
    """
    folder = Path(folder)
    (folder / "checkpoints").mkdir(parents=True, exist_ok=True)
    factories = [worker(make_env) for _ in range(n_envs)]
    vec = SubprocVecEnv(factories, start_method="fork") if n_envs > 1 else DummyVecEnv(factories)
    last = folder / "checkpoints" / "last.zip"
    resuming = resume and last.is_file()
    monitor = folder / "monitor.monitor.csv"
    kept = folder / ".monitor.before-resume.csv"
    if resuming and monitor.is_file():
        os.replace(monitor, kept)
    vec = VecMonitor(vec, str(folder / "monitor"))
    if resuming:
        # VecMonitor truncates its file: put the earlier episodes back and append the new ones to them.
        vec.results_writer.close()
        if kept.is_file():
            os.replace(kept, monitor)
        vec.results_writer = ResultsWriter(str(folder / "monitor"), override_existing=False)
        # SB3's CSV logger truncates too: the earlier rows move to progress.before-<steps>.csv.
        earlier = folder / "logs" / "progress.csv"
        if earlier.is_file():
            steps = json.loads((folder / "checkpoints" / "state.json").read_text())["num_timesteps"]
            os.replace(earlier, folder / "logs" / f"progress.before-{steps}.csv")
    vec.seed(seed)
    if resuming:
        model = PPO.load(str(last), env=vec, device="cpu")
    else:
        model = PPO("MlpPolicy", vec, seed=seed, device="cpu", verbose=0, **ppo_kwargs)
        if init_logits is not None:
            with torch.no_grad():
                model.policy.action_net.bias += torch.as_tensor(init_logits, dtype=model.policy.action_net.bias.dtype)
    model.set_logger(configure(str(folder / "logs"), ["csv", "tensorboard"]))
    checkpoint = AtomicCheckpoint(folder, max(checkpoint_every // n_envs, 1))
    callbacks = [checkpoint]
    eval_vec = None
    if eval_every > 0 and make_eval_env is not None:
        eval_factories = [worker(make_eval_env) for _ in range(eval_episodes)]
        # Wrapped like the training env (SB3's EvalCallback warns on a type mismatch); it logs to no file.
        eval_vec = VecMonitor(SubprocVecEnv(eval_factories, start_method="fork") if eval_episodes > 1 else DummyVecEnv(eval_factories))
        callbacks.append(SeededEval(eval_vec, folder, max(eval_every // n_envs, 1), eval_episodes, eval_seed, early_stop_penalty_m))
    remaining = total_steps - model.num_timesteps
    try:
        if remaining > 0:
            model.learn(total_timesteps=remaining, callback=CallbackList(callbacks), reset_num_timesteps=False, progress_bar=show)
        checkpoint.save()
        save_model_atomic(model, folder / "policy.zip")
    finally:
        vec.close()
        if eval_vec is not None:
            eval_vec.close()
    return model


def worker(make_env: EnvFactory) -> Callable[[], object]:
    """The factory a vectorised-env worker calls: one solver thread, then the environment."""
    def build():
        single_thread()
        return make_env()

    return build
