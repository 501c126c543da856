"""Building the RL environment from a config; the entry point of ``gymnasium.make("asnmpc/ASNMPC-v0")``."""

from __future__ import annotations

import dataclasses

from asnmpc.control.mpc import Mpc
from asnmpc.experiments.build import build_plant, build_track, cache_dir, sigma_ranges
from asnmpc.experiments.config import AppConfig, compose_config
from asnmpc.rl.env import AsnmpcEnv
from asnmpc.rl.spaces import ActionCodec


def build_env(cfg: AppConfig) -> AsnmpcEnv:
    """The environment for ``cfg``: its track, plant, disturbance ranges and an SNMPC built here."""
    settings = dataclasses.replace(cfg.controller.mpc, dt_call=cfg.sim.dt)
    mpc = Mpc(cfg.vehicle, settings, cache_dir(cfg) / "solvers", stochastic=True)
    codec = ActionCodec(cfg.adapt.mode, settings.N, cfg.adapt.kappa_default, cfg.adapt.n_u_default)
    return AsnmpcEnv(build_track(cfg), build_plant(cfg), mpc, cfg.sim, sigma_ranges(cfg.disturbance), cfg.disturbance.period_s, cfg.rl, codec)


def rl_overrides(overrides: list[str] | None = None) -> list[str]:
    """The defaults of training: the SNMPC under the paper noise on monteblanco, then ``overrides``."""
    return ["controller=snmpc", "disturbance=paper", *(overrides or [])]


def make_env(overrides: list[str] | None = None, **_: object) -> AsnmpcEnv:
    """``gymnasium.make("asnmpc/ASNMPC-v0", overrides=["adapt=kappa", ...])``."""
    cfg, _node = compose_config(rl_overrides(overrides))
    return build_env(cfg)
