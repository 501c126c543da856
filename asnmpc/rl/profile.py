"""Where a training's wall time goes (``asnmpc bench --train``): each part in seconds, measured where it happens.

The workers time their own ``env.step`` (``TimedEnv``, in the step's ``info``); the learner times each vector
step (``TimedVecEnv``), each callback (``TimedCallback``) and the log dumps. Per vector step the
workers' mean compute is the env stepping, the slowest's excess over it the lockstep wait (SB3 steps its
environments together), and the rest of the step's wall time the transport. Within a rollout, what no part
claims is the policy's forward pass and the rollout buffer; between two rollouts, it is the PPO update.
"""

from __future__ import annotations

import time
from collections import defaultdict
from collections.abc import Callable

import gymnasium as gym
import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnvWrapper

STEP_S = "step_s"  # the info key of a worker's own step time (s)
PARTS = ("start_up", "env_reset", "env_step", "lockstep_wait", "transport", "policy_and_buffer", "ppo_update", "selection", "checkpoints",
         "logs", "shut_down")


class TrainProfile:
    """Seconds per part of one training (``PARTS``), and the steps and wall time they add up to.

    Two windows alternate: a rollout, whose time no measured part claims is the policy and its buffer, and
    the time between two rollouts, whose unclaimed time is the PPO update (``RolloutClock`` marks them)."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = defaultdict(float)
        self.steps = 0
        self.wall_s = 0.0
        self._window: str | None = None  # the part that the open window's unclaimed time goes to
        self._window_t0 = 0.0
        self._claimed = 0.0  # the measured parts' time inside the open window

    def add(self, part: str, seconds: float) -> None:
        self.seconds[part] += seconds
        self._claimed += seconds

    def timed(self, part: str, fn: Callable) -> Callable:
        """``fn`` with its calls' time added to ``part``."""
        def call(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.add(part, time.perf_counter() - t0)

        return call

    def open_window(self, unclaimed_part: str | None) -> None:
        """Close the open window (its unclaimed time to its part) and open one for ``unclaimed_part`` (None: none)."""
        now = time.perf_counter()
        if self._window is not None:
            self.seconds[self._window] += max(now - self._window_t0 - self._claimed, 0.0)
        self._window, self._window_t0, self._claimed = unclaimed_part, now, 0.0

    def table(self) -> list[dict]:
        """One row per part (s, s per 1,000 steps, share of the wall time), then the measured wall time with the
        steps/h it makes."""
        per_k = 1000.0 / max(self.steps, 1)
        rows = [{"part": p, "seconds": self.seconds[p], "s_per_1000_steps": self.seconds[p] * per_k,
                 "share": self.seconds[p] / self.wall_s if self.wall_s else np.nan} for p in PARTS]
        parts = sum(self.seconds[p] for p in PARTS)
        rows.append({"part": "sum of parts", "seconds": parts, "s_per_1000_steps": parts * per_k,
                     "share": parts / self.wall_s if self.wall_s else np.nan})
        rows.append({"part": f"wall ({self.steps} steps, {self.steps_per_hour:,.0f} steps/h)", "seconds": self.wall_s,
                     "s_per_1000_steps": self.wall_s * per_k, "share": 1.0})
        return rows

    @property
    def steps_per_hour(self) -> float:
        return self.steps / self.wall_s * 3600.0 if self.wall_s else float("nan")


class TimedEnv(gym.Wrapper):
    """A worker's environment that reports the wall time of each of its steps in ``info[STEP_S]``."""

    def step(self, action):
        t0 = time.perf_counter()
        obs, reward, terminated, truncated, info = self.env.step(action)
        info[STEP_S] = time.perf_counter() - t0
        return obs, reward, terminated, truncated, info


class TimedVecEnv(VecEnvWrapper):
    """The learner's side of each vector step, split by the workers' own step times (``TimedEnv``)."""

    def __init__(self, venv, profile: TrainProfile) -> None:
        super().__init__(venv)
        self.profile = profile
        self._t0 = 0.0

    def reset(self):
        t0 = time.perf_counter()
        try:
            return self.venv.reset()
        finally:
            self.profile.add("env_reset", time.perf_counter() - t0)

    def step_async(self, actions) -> None:
        self._t0 = time.perf_counter()
        self.venv.step_async(actions)

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        wall = time.perf_counter() - self._t0
        own = np.array([info.get(STEP_S, 0.0) for info in infos])
        slowest = float(own.max()) if own.size else 0.0
        p = self.profile
        mean = float(own.mean()) if own.size else 0.0
        p.add("env_step", mean)
        p.add("lockstep_wait", slowest - mean)
        p.add("transport", max(wall - slowest, 0.0))
        return obs, rewards, dones, infos


class TimedCallback(BaseCallback):
    """``inner`` with the time of its hooks added to ``part``."""

    def __init__(self, inner: BaseCallback, part: str, profile: TrainProfile) -> None:
        super().__init__()
        self.inner, self.part, self.profile = inner, part, profile

    def _time(self, hook: Callable, *args):
        t0 = time.perf_counter()
        try:
            return hook(*args)
        finally:
            self.profile.add(self.part, time.perf_counter() - t0)

    def init_callback(self, model) -> None:
        super().init_callback(model)
        self.inner.init_callback(model)

    def on_training_start(self, locals_, globals_) -> None:
        self._time(self.inner.on_training_start, locals_, globals_)

    def on_rollout_start(self) -> None:
        self._time(self.inner.on_rollout_start)

    def on_step(self) -> bool:
        return self._time(self.inner.on_step)

    def on_rollout_end(self) -> None:
        self._time(self.inner.on_rollout_end)

    def on_training_end(self) -> None:
        self._time(self.inner.on_training_end)

    def update_locals(self, locals_) -> None:
        self.inner.update_locals(locals_)

    def _on_step(self) -> bool:  # on_step itself is the inner's, timed
        return True


class RolloutClock(BaseCallback):
    """Marks the rollouts and the updates between them for ``TrainProfile``; first in the callback list."""

    def __init__(self, profile: TrainProfile) -> None:
        super().__init__()
        self.profile = profile

    def _on_rollout_start(self) -> None:
        self.profile.open_window("policy_and_buffer")

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        self.profile.open_window("ppo_update")

    def _on_training_end(self) -> None:
        self.profile.open_window(None)
