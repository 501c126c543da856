"""SB3's ``VecEnv`` over Ray actors: each environment worker is a remote actor that builds its own
environment, and so its own solver, on the node where Ray places it; the learner stays on the driver.

A worker steps its environment as SB3's ``SubprocVecEnv`` workers do (``done`` is terminated or truncated,
the terminal observation goes into ``info`` and the environment resets), so with the same seeds the
rollouts are those of ``SubprocVecEnv``. A worker that dies raises ``WorkerLost`` instead of hanging.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.env_util import is_wrapped
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvObs, VecEnvStepReturn

from asnmpc.cluster import connect_ray
from asnmpc.errors import UserError, WorkerLost


class EnvWorker:
    """One environment inside a Ray actor."""

    def __init__(self, factory: Callable[[], gym.Env]) -> None:
        self.env = factory()
        self.reset_info: dict = {}

    def spaces(self) -> tuple[gym.Space, gym.Space]:
        return self.env.observation_space, self.env.action_space

    def step(self, action: np.ndarray) -> tuple:
        """One step in SB3's VecEnv convention, resetting the environment when its episode ends."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        done = terminated or truncated
        info["TimeLimit.truncated"] = truncated and not terminated
        if done:
            info["terminal_observation"] = obs
            obs, self.reset_info = self.env.reset()
        return obs, reward, done, info, self.reset_info

    def reset(self, seed: int | None, options: dict) -> tuple:
        obs, self.reset_info = self.env.reset(seed=seed, **({"options": options} if options else {}))
        return obs, self.reset_info

    def get_attr(self, name: str) -> Any:
        return self.env.get_wrapper_attr(name)

    def set_attr(self, name: str, value: Any) -> None:
        setattr(self.env, name, value)

    def call(self, name: str, args: tuple, kwargs: dict) -> Any:
        return self.env.get_wrapper_attr(name)(*args, **kwargs)

    def is_wrapped(self, wrapper: type[gym.Wrapper]) -> bool:
        return is_wrapped(self.env, wrapper)


def cluster_cpus(address: str | None = None) -> int:
    """The CPUs of the Ray cluster at ``address`` (a local Ray: this machine's cores)."""
    return max(int(connect_ray(address).cluster_resources().get("CPU", 1)), 1)


def connect_workers(n_workers: int, address: str | None = None, num_cpus: float = 1.0):
    """Ray, connected at ``address``, once it is clear that ``n_workers`` actors of ``num_cpus`` each fit the
    cluster: an actor that cannot be placed would wait forever."""
    ray = connect_ray(address)
    need, have = num_cpus * n_workers, ray.cluster_resources().get("CPU", 0.0)
    if need > have:
        raise UserError(f"--n-envs {n_workers}: the Ray cluster has {have:g} CPUs, expected at least {need:g} (one per worker)")
    return ray


class RayVecEnv(VecEnv):
    """``len(factories)`` environments, one per Ray actor, each reserving ``num_cpus`` of the cluster.

    ``num_cpus=0`` suits workers that run only while others wait (the evaluation's, between rollouts).
    """

    def __init__(self, factories: Sequence[Callable[[], gym.Env]], address: str | None = None, num_cpus: float = 1.0) -> None:
        self._ray = connect_workers(len(factories), address, num_cpus)
        actor = self._ray.remote(num_cpus=num_cpus, max_restarts=0)(EnvWorker)
        self.workers = [actor.remote(f) for f in factories]
        self._pending: list | None = None
        self.closed = False
        observation_space, action_space = self._get([self.workers[0].spaces.remote()], [0])[0]
        if not isinstance(observation_space, gym.spaces.Box):
            raise TypeError(f"RayVecEnv stacks Box observations, got {observation_space}")
        super().__init__(len(factories), observation_space, action_space)

    def _get(self, refs: list, indices: Sequence[int]) -> list:
        """The results of ``refs`` (the calls of workers ``indices``); ``WorkerLost`` if a worker died."""
        out = []
        for i, ref in zip(indices, refs, strict=True):
            try:
                out.append(self._ray.get(ref))
            except self._ray.exceptions.RayActorError as e:
                raise WorkerLost(f"environment worker {i} (a Ray actor) died: {type(e).__name__}") from None
        return out

    def step_async(self, actions: np.ndarray) -> None:
        self._pending = [w.step.remote(a) for w, a in zip(self.workers, actions, strict=True)]

    def step_wait(self) -> VecEnvStepReturn:
        results = self._get(self._pending, range(self.num_envs))
        self._pending = None
        obs, rewards, dones, infos, self.reset_infos = zip(*results, strict=True)
        return np.stack(obs), np.stack(rewards), np.stack(dones), infos

    def reset(self) -> VecEnvObs:
        calls = [w.reset.remote(s, o) for w, s, o in zip(self.workers, self._seeds, self._options, strict=True)]
        obs, self.reset_infos = zip(*self._get(calls, range(self.num_envs)), strict=True)
        self._reset_seeds()
        self._reset_options()
        return np.stack(obs)

    def close(self) -> None:
        """Stop the actors (a dead one included) without waiting on them."""
        if self.closed:
            return
        for w in self.workers:
            self._ray.kill(w)
        self.closed = True

    def _each(self, indices: VecEnvIndices, call: Callable) -> list:
        idx = list(self._get_indices(indices))
        return self._get([call(self.workers[i]) for i in idx], idx)

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return self._each(indices, lambda w: w.get_attr.remote(attr_name))

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        self._each(indices, lambda w: w.set_attr.remote(attr_name, value))

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs) -> list[Any]:
        return self._each(indices, lambda w: w.call.remote(method_name, method_args, method_kwargs))

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return self._each(indices, lambda w: w.is_wrapped.remote(wrapper_class))
