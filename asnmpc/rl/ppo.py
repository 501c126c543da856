"""PPO training of the look-ahead agent (Stable-Baselines3) with progress, checkpoints and resume.

Policy network: SB3's MlpPolicy, two tanh layers (``ppo.net_arch``, default 64 x 64) for the policy and
the value function, on the normalised observation. SB3's callbacks do the bookkeeping: fresh episodes at
every rollout start (``FreshEpisodes``), so that the checkpoint taken there (``checkpoints/last.zip``,
written atomically at least every ``ppo.checkpoint_every`` steps) holds the whole training state and
``resume`` continues it exactly; an evaluation on fixed seeds before the first step and every
``ppo.eval_every`` steps (the best is ``best.zip``) and the progress bar. SB3's ``CheckpointCallback``
saves within a rollout, where the environments' state would be lost.
"""

from __future__ import annotations

import csv
import json
import os
import random
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, EvalCallback, ProgressBarCallback
from stable_baselines3.common.logger import configure
from stable_baselines3.common.monitor import ResultsWriter
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv, VecMonitor

from asnmpc.atomic import write_atomic, write_text_atomic
from asnmpc.errors import UserError
from asnmpc.threads import single_thread

EnvFactory = Callable[[], object]
TRAIN_EXECUTORS = ("local", "ray")


MONITOR_HEADER_LINES = 2  # SB3's monitor CSV: a JSON comment line and the column names, then one row per episode
RESUME_ENTRY = "asnmpc_resume.json"  # an extra member of a checkpoint zip (SB3's loader reads only its own)


def save_model_atomic(model: PPO, path: Path, resume_state: dict | None = None) -> None:
    """Save the model (a zip) so that ``path`` is always a whole file; ``resume_state`` (JSON) goes into the same zip."""

    def write(tmp: Path) -> None:
        with open(tmp, "wb") as f:
            model.save(f)
        if resume_state is not None:
            with zipfile.ZipFile(tmp, "a") as z:
                z.writestr(RESUME_ENTRY, json.dumps(resume_state))

    write_atomic(path, write)


def rng_state() -> dict:
    """The global generators a PPO update draws from: torch (actions), numpy (minibatches), Python's."""
    kind, keys, pos, has_gauss, gauss = np.random.get_state()
    version, internal, gauss_next = random.getstate()
    return {"torch": torch.get_rng_state().tolist(), "numpy": [kind, keys.tolist(), pos, has_gauss, gauss],
            "python": [version, list(internal), gauss_next]}


def set_rng_state(state: dict) -> None:
    torch.set_rng_state(torch.tensor(state["torch"], dtype=torch.uint8))
    kind, keys, pos, has_gauss, gauss = state["numpy"]
    np.random.set_state((kind, np.array(keys, dtype=np.uint32), pos, has_gauss, gauss))
    version, internal, gauss_next = state["python"]
    random.setstate((version, tuple(internal), gauss_next))


def read_resume_state(path: Path) -> dict | None:
    """The resume state saved in a checkpoint zip; None for a checkpoint written without one."""
    with zipfile.ZipFile(path) as z:
        return json.loads(z.read(RESUME_ENTRY)) if RESUME_ENTRY in z.namelist() else None


def episode_seed(seed: int, num_timesteps: int) -> int:
    """The seed of the episodes that start the rollout at ``num_timesteps`` (worker i adds i)."""
    return int(np.random.SeedSequence([seed, num_timesteps]).generate_state(1)[0] >> 1)


class FreshEpisodes(BaseCallback):
    """Starts every rollout with new episodes seeded by ``episode_seed(seed, num_timesteps)``.

    The episodes that were running are cut (PPO bootstraps their last step from the value function, as
    for a time limit), so nothing of the environments carries over a rollout boundary: a checkpoint
    taken there (the model, the optimizer and ``rng_state``) is the whole state of the training, and a
    resumed training repeats an uninterrupted one bit for bit.
    """

    def __init__(self, seed: int) -> None:
        super().__init__()
        self.seed = seed

    def _on_rollout_start(self) -> None:
        env = self.training_env
        env.seed(episode_seed(self.seed, int(self.num_timesteps)))
        self.model._last_obs = env.reset()
        self.model._last_episode_starts = np.ones((env.num_envs,), dtype=bool)

    def _on_step(self) -> bool:
        return True


class AtomicCheckpoint(BaseCallback):
    """The one resumable checkpoint, ``checkpoints/last.zip``: policy, optimizer state and the random
    generators (``rng_state``) with the number of monitor rows written by then, saved atomically at the
    first rollout start after every ``every`` environment steps, and at the end. The step counter is
    repeated in ``state.json`` for people and scripts."""

    def __init__(self, folder: Path, every: int, monitor: Path) -> None:
        super().__init__()
        self.folder, self.every, self.monitor = folder, every, monitor
        self._saved_block = -1

    def _on_training_start(self) -> None:
        # A new training saves at its first rollout start too: there is always a checkpoint to resume from.
        self._saved_block = self.num_timesteps // self.every if self.num_timesteps > 0 else -1

    def _on_rollout_start(self) -> None:
        if self.num_timesteps // self.every > self._saved_block:
            self.save()

    def _on_step(self) -> bool:
        return True

    def save(self) -> None:
        n = int(self.model.num_timesteps)
        rows = max(len(self.monitor.read_text().splitlines()) - MONITOR_HEADER_LINES, 0) if self.monitor.is_file() else 0
        save_model_atomic(self.model, self.folder / "checkpoints" / "last.zip",
                          {"num_timesteps": n, "monitor_rows": rows, "rng": rng_state()})
        write_text_atomic(self.folder / "checkpoints" / "state.json", json.dumps({"num_timesteps": n}))
        self._saved_block = n // self.every


@dataclass(frozen=True)
class SelectionScore:
    """How an evaluation ranks policies (lower is better), in metres: the mean over episodes of the max |e_lat|,
    plus ``early_stop_m`` per early-stopped episode (off the track, a NaN) and ``violated_interval_m`` and
    ``infeasible_interval_m`` per interval (one agent step) with a true-h violation or an infeasible SNMPC call,
    each averaged over the episodes. All zero but the first: the max |e_lat| with early stops alone."""

    early_stop_m: float = 10.0
    violated_interval_m: float = 0.0
    infeasible_interval_m: float = 0.0

    def __call__(self, e_lat: np.ndarray, early: np.ndarray, violated: np.ndarray, infeasible: np.ndarray) -> float:
        """The score of episodes with these max |e_lat| (m), early-stop flags and interval counts."""
        return float(np.mean(e_lat) + self.early_stop_m * np.mean(early) + self.violated_interval_m * np.mean(violated)
                     + self.infeasible_interval_m * np.mean(infeasible))


EVAL_COLUMNS = ["num_timesteps", "eval_return", "mean_max_abs_e_lat_m", "early_stops", "violated_intervals", "infeasible_intervals", "score"]


def _append_eval_row(path: Path, row: list) -> None:
    """Append ``row`` to ``eval.csv`` under ``EVAL_COLUMNS``; a file of an older asnmpc, without the interval
    counts, is first rewritten (atomically) with those columns empty in its rows."""
    if path.is_file():
        table = pd.read_csv(path)
        if list(table.columns) != EVAL_COLUMNS:
            write_text_atomic(path, table.reindex(columns=EVAL_COLUMNS).to_csv(index=False))
    new = not path.is_file()
    with open(path, "a", newline="") as f:
        w = csv.writer(f)
        if new:
            w.writerow(EVAL_COLUMNS)
        w.writerow(row)


class SeededEval(EvalCallback):
    """SB3's evaluation callback, run on the same seeds at every evaluation so that the results compare.

    Each evaluation plays ``n_episodes`` deterministic episodes (in parallel when ``eval_env`` has several
    workers) and ranks the policy by ``score`` (``SelectionScore``). A row goes to ``eval.csv`` (the mean
    violated and infeasible intervals per episode with it); a new lowest score is saved atomically as
    ``best.zip`` and kept in ``eval.json``, so the best survives a resume. One episode's return picked worse
    policies: max |e_lat| varies a lot by seed. A new training is evaluated before its first step too: its
    first row scores the starting policy, which stays ``best.zip`` until a later one beats it.
    """

    def __init__(self, eval_env, folder: Path, eval_freq: int, n_episodes: int, seed: int, score: SelectionScore,
                 best_name: str = "best.zip") -> None:
        super().__init__(eval_env, n_eval_episodes=n_episodes, eval_freq=eval_freq, deterministic=True, warn=False, verbose=0)
        self.folder, self.seed, self.score, self.best_name = folder, seed, score, best_name
        state = folder / "eval.json"
        self.best_score = float(json.loads(state.read_text())["best_score"]) if state.is_file() else float("inf")
        self._running: dict[int, np.ndarray] = {}
        self._episodes: list[np.ndarray] = []

    def _log_success_callback(self, locals_: dict, globals_: dict) -> None:
        """Called by ``evaluate_policy`` after every step of every evaluation worker ``i``: per episode, its
        max |e_lat| (m), the violated and infeasible intervals and, at its end, whether it stopped early."""
        super()._log_success_callback(locals_, globals_)
        i, info = locals_["i"], locals_["info"]
        run = self._running.get(i, np.zeros(4))
        run = np.array([max(run[0], float(info.get("max_abs_e_lat_m", 0.0))), 0.0,
                        run[2] + bool(info.get("violated", False)), run[3] + bool(info.get("infeasible", False))])
        if locals_["done"]:
            run[1] = info.get("stop_reason") not in (None, "duration", "lap")
            self._episodes.append(run)
            self._running.pop(i, None)
        else:
            self._running[i] = run

    def _on_training_start(self) -> None:
        # Count calls from the step counter, so that a resumed training evaluates at the same steps.
        self.n_calls = self.num_timesteps // self.training_env.num_envs
        if self.num_timesteps == 0:
            self._on_step()

    def _on_step(self) -> bool:
        due = self.eval_freq > 0 and self.n_calls % self.eval_freq == 0
        if due:
            self.eval_env.seed(self.seed)
            self._running, self._episodes = {}, []
        keep_going = super()._on_step()
        if due:
            n = int(self.num_timesteps)
            e_lat, early, violated, infeasible = np.array(self._episodes).T
            score = self.score(e_lat, early, violated, infeasible)
            _append_eval_row(self.folder / "eval.csv", [n, float(self.last_mean_reward), float(np.mean(e_lat)), int(early.sum()),
                                                        float(np.mean(violated)), float(np.mean(infeasible)), score])
            if score < self.best_score:
                self.best_score = score
                save_model_atomic(self.model, self.folder / self.best_name)
                write_text_atomic(self.folder / "eval.json", json.dumps({"best_score": score, "num_timesteps": n}))
        return keep_going


def _keep_rows(path: Path, column: str, up_to: int, header_lines: int = 1) -> None:
    """Drop the rows of the CSV ``path`` whose ``column`` exceeds ``up_to`` (atomically)."""
    if not path.is_file():
        return
    lines = path.read_text().splitlines(keepends=True)
    col = next(csv.reader([lines[header_lines - 1]])).index(column) if len(lines) >= header_lines else 0
    kept = [ln for ln in lines[header_lines:] if float(next(csv.reader([ln]))[col]) <= up_to]
    write_text_atomic(path, "".join(lines[:header_lines] + kept))


def _rewind_logs(folder: Path, state: dict) -> None:
    """Put the folder's logs back to the checkpoint ``state``: what was written after it is written again."""
    n = state["num_timesteps"]
    monitor = folder / "monitor.monitor.csv"
    if monitor.is_file():
        lines = monitor.read_text().splitlines(keepends=True)
        write_text_atomic(monitor, "".join(lines[: MONITOR_HEADER_LINES + state["monitor_rows"]]))
    _keep_rows(folder / "eval.csv", "num_timesteps", n)
    progress, before = folder / "logs" / "progress.csv", folder / "logs" / f"progress.before-{n}.csv"
    if progress.is_file():  # SB3's CSV logger truncates its file: the earlier rows move aside
        if before.is_file():  # resumed from this checkpoint before: all the current rows come after it
            progress.unlink()
        else:
            _keep_rows(progress, "time/total_timesteps", n)
            os.replace(progress, before)


def train(folder: Path, make_env: EnvFactory, n_envs: int, total_steps: int, ppo_kwargs: dict, seed: int,
          checkpoint_every: int, eval_every: int, make_eval_env: EnvFactory | None = None, eval_episodes: int = 1,
          eval_seed: int = 12345, resume: bool = False, show: bool = True, init_logits: np.ndarray | None = None, init_params: dict | None = None,
          score: SelectionScore = SelectionScore(), say: Callable[[str], None] = print, best_name: str = "best.zip",
          final_name: str = "policy.zip", executor: str = "local", address: str | None = None) -> PPO:
    """Train (or continue) PPO in ``folder``; returns the model, saved as ``final_name`` at the end, the best
    evaluation's policy as ``best_name``.

    ``init_logits`` is added to the bias of a new policy's action head (see ``ActionCodec.logit_offsets``);
    ``init_params`` (a policy's ``state_dict``) replaces a new policy's parameters.
    ``checkpoint_every`` and ``eval_every`` count environment steps over all ``n_envs`` workers; an
    evaluation runs ``eval_episodes`` deterministic episodes of ``make_eval_env``, one worker each, from
    ``eval_seed``, ranked by ``score`` (see ``SeededEval``). Every rollout starts with fresh episodes
    (``FreshEpisodes``), so a resumed training is the uninterrupted one: the same policy, bit for bit, when
    no QP hit its time limit (``controller.mpc.qp_time_limit_s``, the one input that depends on the machine's speed).
    ``executor`` and ``address`` say where the workers run (``vector_env``); the training is the same on each.
    """
    folder = Path(folder)
    (folder / "checkpoints").mkdir(parents=True, exist_ok=True)
    vec = vector_env([worker(make_env) for _ in range(n_envs)], executor, address)
    last = folder / "checkpoints" / "last.zip"
    resuming = resume and last.is_file()
    state = read_resume_state(last) if resuming else None
    if resuming and state is None:
        say(f"{last}: a checkpoint without its random state (an older asnmpc): training continues, not as it would have uninterrupted")
    if state is not None:
        _rewind_logs(folder, state)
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
        if state is None and (folder / "logs" / "progress.csv").is_file():
            steps = json.loads((folder / "checkpoints" / "state.json").read_text())["num_timesteps"]
            os.replace(folder / "logs" / "progress.csv", folder / "logs" / f"progress.before-{steps}.csv")
    vec.seed(seed)
    if resuming:
        model = PPO.load(str(last), env=vec, device="cpu")
    else:
        model = PPO("MlpPolicy", vec, seed=seed, device="cpu", verbose=0, **ppo_kwargs)
        if init_params is not None:
            model.policy.load_state_dict(init_params)
        if init_logits is not None:
            with torch.no_grad():
                model.policy.action_net.bias += torch.as_tensor(init_logits, dtype=model.policy.action_net.bias.dtype)
    model.set_logger(configure(str(folder / "logs"), ["csv", "tensorboard"]))
    checkpoint = AtomicCheckpoint(folder, max(checkpoint_every, 1), monitor)
    callbacks = [FreshEpisodes(seed), checkpoint]
    eval_vec = None
    if eval_every > 0 and make_eval_env is not None:
        # Its workers run only between rollouts, so on Ray they reserve no CPU of the training's.
        evaluators = vector_env([worker(make_eval_env) for _ in range(eval_episodes)], executor, address, num_cpus=0.0)
        eval_vec = VecMonitor(evaluators)  # wrapped like the training env (SB3's EvalCallback warns on a mismatch); logs to no file
        callbacks.append(SeededEval(eval_vec, folder, max(eval_every // n_envs, 1), eval_episodes, eval_seed, score, best_name))
    bar = ClosingProgressBar() if show else None
    if bar is not None:
        callbacks.append(bar)  # last, where SB3's progress_bar=True puts it
    remaining = total_steps - model.num_timesteps
    if state is not None:
        set_rng_state(state["rng"])  # after the load, which re-seeds them
    try:
        if remaining > 0:
            model.learn(total_timesteps=remaining, callback=CallbackList(callbacks), reset_num_timesteps=False)
        checkpoint.save()
        save_model_atomic(model, folder / final_name)
    finally:
        if bar is not None:
            bar.close()
        vec.close()
        if eval_vec is not None:
            eval_vec.close()
    return model


class ClosingProgressBar(ProgressBarCallback):
    """SB3's progress bar, which ``close`` stops also when the training ends on an error (a dead worker, Ctrl-C).

    SB3 closes it only at a normal end; left open, its rich display is stopped by the garbage collector at
    interpreter exit, where joining its refresh thread can hang the process after the error line.
    """

    def close(self) -> None:
        if hasattr(self, "pbar"):
            self.pbar.close()  # idempotent


def check_train_executor(executor: str) -> None:
    """A ``UserError`` for an executor that training workers cannot run on."""
    if executor not in TRAIN_EXECUTORS:
        raise UserError(f"--executor {executor}: expected one of {', '.join(TRAIN_EXECUTORS)}")


def vector_env(factories: list[EnvFactory], executor: str = "local", address: str | None = None, num_cpus: float = 1.0) -> VecEnv:
    """The workers of ``factories``: forked processes here (``local``; one runs in this process), or Ray actors
    (``ray``, on the cluster at ``address``, each reserving ``num_cpus``)."""
    if executor == "ray":
        from asnmpc.rl.ray_vec_env import RayVecEnv

        return RayVecEnv(factories, address, num_cpus)
    check_train_executor(executor)
    return SubprocVecEnv(factories, start_method="fork") if len(factories) > 1 else DummyVecEnv(factories)


def worker(make_env: EnvFactory) -> Callable[[], object]:
    """The factory a vectorised-env worker calls: one solver thread, then the environment."""
    def build():
        single_thread()
        return make_env()

    return build
