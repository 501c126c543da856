"""PPO training of the look-ahead agent (Stable-Baselines3) with progress, checkpoints and resume.

Policy network: SB3's MlpPolicy, two tanh layers (``ppo.net_arch``, default 64 x 64) for the policy and
the value function, on the normalised observation. Checkpoints are written atomically every
``ppo.checkpoint_every`` steps to ``checkpoints/last.zip``; ``resume`` continues from it with the same step
counter. A fixed-seed evaluation episode runs every ``ppo.eval_every`` steps; the best is ``best.zip``.
"""

from __future__ import annotations

import csv
import json
import os
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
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


class TrainingCallback(BaseCallback):
    """Progress bar (steps/s, mean episode reward), atomic checkpoints and periodic evaluation."""

    def __init__(self, folder: Path, total: int, checkpoint_every: int, eval_every: int, evaluate: Callable[[PPO], float] | None, show: bool) -> None:
        super().__init__()
        self.folder, self.total = folder, total
        self.checkpoint_every, self.eval_every = checkpoint_every, eval_every
        self.evaluate = evaluate
        self.show = show
        self._next_ckpt = self._next_eval = 0
        self._bar: Progress | None = None
        self._t0 = time.perf_counter()
        self._n0 = 0
        state = folder / "eval.json"
        self.best = json.loads(state.read_text())["best_return"] if state.is_file() else -np.inf

    def _on_training_start(self) -> None:
        n = self.model.num_timesteps
        self._n0 = n
        self._next_ckpt = (n // self.checkpoint_every + 1) * self.checkpoint_every
        self._next_eval = (n // self.eval_every + 1) * self.eval_every
        if self.show:
            self._bar = Progress(TextColumn("train"), BarColumn(), MofNCompleteColumn(), TextColumn("{task.fields[rate]:.2f} steps/s"),
                                 TextColumn("ep_rew {task.fields[rew]}"), TimeElapsedColumn())
            self._bar.start()
            self._task = self._bar.add_task("steps", total=self.total, completed=n, rate=0.0, rew="-")

    def _on_step(self) -> bool:
        n = self.model.num_timesteps
        if self._bar is not None:
            rate = (n - self._n0) / max(time.perf_counter() - self._t0, 1e-9)
            buf = self.model.ep_info_buffer
            rew = f"{np.mean([e['r'] for e in buf]):.2f}" if buf else "-"
            self._bar.update(self._task, completed=n, rate=rate, rew=rew)
        if n >= self._next_ckpt:
            self.checkpoint()
            self._next_ckpt += self.checkpoint_every
        if self.evaluate is not None and n >= self._next_eval:
            self._run_eval(n)
            self._next_eval += self.eval_every
        return True

    def checkpoint(self) -> None:
        save_model_atomic(self.model, self.folder / "checkpoints" / "last.zip")
        write_text_atomic(self.folder / "checkpoints" / "state.json", json.dumps({"num_timesteps": int(self.model.num_timesteps)}))

    def _run_eval(self, n: int) -> None:
        ret = float(self.evaluate(self.model))
        new = not (self.folder / "eval.csv").is_file()
        with open(self.folder / "eval.csv", "a", newline="") as f:
            w = csv.writer(f)
            if new:
                w.writerow(["num_timesteps", "eval_return"])
            w.writerow([n, ret])
        if ret > self.best:
            self.best = ret
            save_model_atomic(self.model, self.folder / "best.zip")
            write_text_atomic(self.folder / "eval.json", json.dumps({"best_return": ret, "num_timesteps": n}))

    def _on_training_end(self) -> None:
        if self._bar is not None:
            self._bar.stop()


def evaluation_episode(make_env: EnvFactory, seed: int) -> Callable[[PPO], float]:
    """A function that runs one deterministic episode with a fixed seed and returns its return."""
    env = make_env()

    def run(model: PPO) -> float:
        obs, _ = env.reset(seed=seed, options={"start_s": 0.0})
        total, done = 0.0, False
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, r, term, trunc, _ = env.step(action)
            total += r
            done = term or trunc
        return total

    return run


def train(folder: Path, make_env: EnvFactory, n_envs: int, total_steps: int, ppo_kwargs: dict, seed: int,
          checkpoint_every: int, eval_every: int, eval_seed: int = 12345, resume: bool = False, show: bool = True) -> PPO:
    """Train (or continue) PPO in ``folder``; returns the model, saved as ``policy.zip`` at the end."""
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
    model.set_logger(configure(str(folder / "logs"), ["csv", "tensorboard"]))
    evaluate = evaluation_episode(make_env, eval_seed) if eval_every > 0 else None
    cb = TrainingCallback(folder, total_steps, checkpoint_every, max(eval_every, 1), evaluate, show)
    remaining = total_steps - model.num_timesteps
    try:
        if remaining > 0:
            model.learn(total_timesteps=remaining, callback=cb, reset_num_timesteps=False, progress_bar=False)
        cb.checkpoint()
        save_model_atomic(model, folder / "policy.zip")
    finally:
        vec.close()
    return model


def worker(make_env: EnvFactory) -> Callable[[], object]:
    """The factory a vectorised-env worker calls: one solver thread, then the environment."""
    def build():
        single_thread()
        return make_env()

    return build
