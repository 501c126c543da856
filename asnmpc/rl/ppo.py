"""PPO training of the look-ahead agent (Stable-Baselines3) with progress, checkpoints and resume.

Policy network: SB3's MlpPolicy, two tanh layers (``ppo.net_arch``, default 64 x 64) for the policy and
the value function, on the normalised observation. SB3's callbacks do the bookkeeping: fresh episodes at
every rollout start and the resumable checkpoint (``rl/checkpoint.py``), an evaluation on fixed seeds
before the first step and every ``ppo.eval_every`` steps (``rl/selection.py``; the best is ``best.zip``)
and the progress bar.
"""

from __future__ import annotations

import contextlib
import functools
import os
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, ProgressBarCallback
from stable_baselines3.common.logger import configure
from stable_baselines3.common.monitor import ResultsWriter
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv, VecMonitor

from asnmpc.errors import UserError, read_json
from asnmpc.rl.policy import load_model
from asnmpc.rl.profile import RolloutClock, TimedCallback, TimedEnv, TimedVecEnv, TrainProfile
from asnmpc.rl.checkpoint import AtomicCheckpoint, FreshEpisodes, resume_checkpoint, rewind_logs, save_policy_atomic, set_rng_state
from asnmpc.rl.selection import SeededEval, SelectionScore
from asnmpc.signals import StopRequest, deferred_stop, leave_signals_to_parent
from asnmpc.threads import single_thread

EnvFactory = Callable[[], object]
TRAIN_EXECUTORS = ("local", "ray")


def new_model(vec, seed: int, ppo_kwargs: dict, init_logits: np.ndarray | None = None, init_params: dict | None = None) -> PPO:
    """A new PPO model on ``vec``: with ``init_params`` (a policy's ``state_dict``) as its parameters, or with
    ``init_logits`` added to the bias of its action head (``ActionCodec.logit_offsets``)."""
    model = PPO("MlpPolicy", vec, seed=seed, device="cpu", verbose=0, **ppo_kwargs)
    if init_params is not None:
        model.policy.load_state_dict(init_params)
    if init_logits is not None:
        with torch.no_grad():
            model.policy.action_net.bias += torch.as_tensor(init_logits, dtype=model.policy.action_net.bias.dtype)
    return model


def train(folder: Path, make_env: EnvFactory, n_envs: int, total_steps: int, ppo_kwargs: dict, seed: int,
          checkpoint_every: int, eval_every: int, make_eval_envs: list[EnvFactory] | None = None, eval_seed: int = 12345,
          resume: bool = False, show: bool = True, init_logits: np.ndarray | None = None, init_params: dict | None = None,
          score: SelectionScore = SelectionScore(), say: Callable[[str], None] = print, best_name: str = "best.zip",
          final_name: str = "policy.zip", executor: str = "local", address: str | None = None, keep_evaluated: bool = False,
          profile: TrainProfile | None = None, resume_from: str = "last") -> PPO:
    """Train (or continue, from the checkpoint ``resume_from``: ``last`` or ``previous``) PPO in ``folder``; returns the model, saved as ``final_name`` at the end, the best
    evaluation's policy as ``best_name``.

    ``init_logits`` is added to the bias of a new policy's action head (see ``ActionCodec.logit_offsets``);
    ``init_params`` (a policy's ``state_dict``) replaces a new policy's parameters.
    ``checkpoint_every`` and ``eval_every`` count environment steps over all ``n_envs`` workers; an
    evaluation runs one deterministic episode of each of ``make_eval_envs``, one worker each, from
    ``eval_seed``, ranked by ``score`` (see ``SeededEval``; ``keep_evaluated`` keeps every evaluated policy).
    Every rollout starts with fresh episodes
    (``FreshEpisodes``), so a resumed training is the uninterrupted one: the same policy, bit for bit, when
    no QP hit its time limit (``controller.mpc.qp_time_limit_s``, the one input that depends on the machine's speed).
    ``executor`` and ``address`` say where the workers run (``vector_env``); the training is the same on each.
    ``profile`` (``asnmpc bench --train``) is told where the wall time goes (``rl/profile.py``).
    """
    t_entry = time.perf_counter()
    folder = Path(folder)
    (folder / "checkpoints").mkdir(parents=True, exist_ok=True)
    timed = (lambda part, cb: TimedCallback(cb, part, profile)) if profile is not None else (lambda part, cb: cb)
    # Whatever ends the training, an error or a signal, the workers started here are stopped before it returns.
    with deferred_stop() as stop, contextlib.ExitStack() as workers:  # a signal stops it between two steps (asnmpc.signals)
        # A missing or damaged checkpoint fails here, before any worker starts.
        chosen = resume_checkpoint(folder, resume_from) if resume else None
        resuming = chosen is not None
        last, state = chosen if resuming else (folder / "checkpoints" / "last.zip", None)
        if resuming and state is None:
            say(f"{last}: a checkpoint without its random state (an older asnmpc): training continues, not as it would have uninterrupted")
        if state is not None:  # a damaged log fails here too
            rewind_logs(folder, state)
        make = functools.partial(_timed_env, make_env) if profile is not None else make_env
        vec = vector_env([worker(make) for _ in range(n_envs)], executor, address)
        workers.callback(lambda: vec.close())  # the outermost wrapper at the end, which closes the ones inside
        if profile is not None:
            vec = TimedVecEnv(vec, profile)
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
                steps = read_json(folder / "checkpoints" / "state.json", "num_timesteps")["num_timesteps"]
                os.replace(folder / "logs" / "progress.csv", folder / "logs" / f"progress.before-{steps}.csv")
        vec.seed(seed)
        if resuming:
            model = load_model(last, "checkpoint", env=vec)
        else:
            model = new_model(vec, seed, ppo_kwargs, init_logits, init_params)
        model.set_logger(configure(str(folder / "logs"), ["csv", "tensorboard"]))
        checkpoint = AtomicCheckpoint(folder, max(checkpoint_every, 1), monitor)
        callbacks = [FreshEpisodes(seed), timed("checkpoints", checkpoint), StopWhenAsked(stop)]  # resets: TimedVecEnv
        if profile is not None:
            callbacks.insert(0, RolloutClock(profile))
            model.logger.dump = profile.timed("logs", model.logger.dump)  # the logger is not saved with the model
        if eval_every > 0 and make_eval_envs:
            # Its workers run only between rollouts, so on Ray they reserve no CPU of the training's.
            eval_episodes = len(make_eval_envs)
            evaluators = vector_env([worker(f) for f in make_eval_envs], executor, address, num_cpus=0.0)
            workers.callback(evaluators.close)
            eval_vec = VecMonitor(evaluators)  # wrapped like the training env (SB3's EvalCallback warns on a mismatch); logs to no file
            callbacks.append(timed("selection", SeededEval(eval_vec, folder, max(eval_every // n_envs, 1), eval_episodes, eval_seed, score,
                                                           best_name, between_steps=stop.check, keep_evaluated=keep_evaluated)))
        if show:
            bar = ClosingProgressBar()
            workers.callback(bar.close)  # first of all: its display thread
            callbacks.append(timed("logs", bar))  # last, where SB3's progress_bar=True puts it
        remaining = total_steps - model.num_timesteps
        if state is not None:
            set_rng_state(state["rng"])  # after the load, which re-seeds them
        steps_before = model.num_timesteps
        if profile is not None:
            profile.add("start_up", time.perf_counter() - t_entry)
        if remaining > 0:
            model.learn(total_timesteps=remaining, callback=CallbackList(callbacks), reset_num_timesteps=False)
        t_end = time.perf_counter()
        checkpoint.save()
        save_policy_atomic(model, folder / final_name)
        if profile is not None:
            profile.add("checkpoints", time.perf_counter() - t_end)
        t_close = time.perf_counter()
    if profile is not None:
        profile.add("shut_down", time.perf_counter() - t_close)
        profile.steps = model.num_timesteps - steps_before
        profile.wall_s = time.perf_counter() - t_entry
    return model


def _timed_env(make_env: EnvFactory) -> object:
    """``make_env``'s environment reporting its steps' wall time (``TimedEnv``)."""
    return TimedEnv(make_env())


class StopWhenAsked(BaseCallback):
    """Ends ``learn`` with ``KeyboardInterrupt`` after the environment step during which Ctrl-C or SIGTERM came
    (``StopRequest``): every worker has answered by then."""

    def __init__(self, stop: StopRequest) -> None:
        super().__init__()
        self.stop = stop

    def _on_step(self) -> bool:
        self.stop.check()
        return True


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
    if len(factories) == 1:
        return DummyVecEnv(factories)
    return SubprocVecEnv([_forked(f) for f in factories], start_method="fork")


def _forked(make_env: EnvFactory) -> Callable[[], object]:
    """``make_env`` in a forked worker, which first leaves Ctrl-C and SIGTERM to the trainer: it closes its
    workers itself (``asnmpc.signals``)."""
    def build():
        leave_signals_to_parent(terminable=False)  # first: importing torch takes seconds
        return make_env()

    return build


def worker(make_env: EnvFactory) -> Callable[[], object]:
    """The factory a vectorised-env worker calls: one solver thread, then the environment."""
    def build():
        single_thread()
        return make_env()

    return build
