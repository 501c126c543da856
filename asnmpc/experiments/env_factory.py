"""The RL environment of a config, built around the same closed loop as every command, and its
Gymnasium entry point: importing this module registers ``asnmpc/ASNMPC-v0``."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import gymnasium
import numpy as np

from asnmpc.control.mpc import Mpc
from asnmpc.errors import UserError, check_choice
from asnmpc.experiments.build import build_controller, build_loop, build_track, planning_ggv
from asnmpc.experiments.config import AppConfig, compose_config
from asnmpc.experiments.scenarios import with_scenario
from asnmpc.rl.env import AsnmpcEnv
from asnmpc.rl.spaces import KAPPA_MAX, ActionCodec
from asnmpc.track.generator import random_layout
from asnmpc.track.store import layout_track
from asnmpc.track.track import Track

RANDOM = "random"  # in rl.tracks: a new random layout each episode
ASSUMPTION_REDRAWS = ("episode", "period")
VIOLATED_MODES = ("replace", "add")  # rl.reward_violated_mode
ENV_ID = "asnmpc/ASNMPC-v0"


def build_env(cfg: AppConfig) -> AsnmpcEnv:
    """The environment for ``cfg``: ``build_loop`` around the config's SNMPC, runs ``rl.time_limit_s`` long
    (stopping at the lap with ``rl.stop_at_lap``); kappa and n_u that the agent does not adapt stay at
    ``controller.mpc.kappa`` and ``controller.mpc.n_u``."""
    if cfg.controller.name != "snmpc":
        raise UserError(f"controller: the agent adapts the SNMPC, got controller={cfg.controller.name} (expected snmpc)")
    if not cfg.rl.time_limit_s > 0:
        raise UserError(f"rl.time_limit_s: expected > 0, got {cfg.rl.time_limit_s}")
    check_choice("rl.reward_violated_mode", cfg.rl.reward_violated_mode, VIOLATED_MODES)
    check_assumption_factor(cfg)
    check_kappa_schedule(cfg)
    fixed = fixed_assumptions(cfg)
    if cfg.rl.observe_estimate and cfg.estimator.name == "none":
        raise UserError("rl.observe_estimate: the agent observes the online noise estimate, so it needs estimator=innovation (got estimator=none)")
    if cfg.rl.choose_estimate and (not cfg.rl.observe_estimate or cfg.controller.sigma_assumption == "estimated"):
        raise UserError("rl.choose_estimate: the agent chooses between the assumption and the online estimate, so it needs "
                        "rl.observe_estimate=true and controller.sigma_assumption accurate or fixed "
                        f"(got rl.observe_estimate={cfg.rl.observe_estimate}, controller.sigma_assumption={cfg.controller.sigma_assumption})")
    sim = dataclasses.replace(cfg.sim, duration_s=cfg.rl.time_limit_s, stop_at_lap=cfg.rl.stop_at_lap)
    cfg = dataclasses.replace(cfg, sim=sim)
    mpc = build_controller(cfg)
    assert isinstance(mpc, Mpc)
    codec = ActionCodec(cfg.adapt.mode, mpc.s.N, mpc.kappa, mpc.n_u, cfg.rl.choose_estimate)
    return AsnmpcEnv(build_loop(cfg, mpc), cfg.rl, codec, track_source(cfg), fixed)


def check_assumption_factor(cfg: AppConfig) -> None:
    """``rl.assumption_factor`` is empty or a range 0 < lo <= hi; it and ``rl.assumption_scenarios`` replace the
    accurate assumption only."""
    f, redraw = list(cfg.rl.assumption_factor), cfg.rl.assumption_redraw
    check_choice("rl.assumption_redraw", redraw, ASSUMPTION_REDRAWS)
    if f and (len(f) != 2 or not all(np.isfinite(f)) or not 0 < f[0] <= f[1]):
        raise UserError(f"rl.assumption_factor: expected a range [lo, hi] with 0 < lo <= hi, got {f}")
    for key, on in (("rl.assumption_factor", bool(f)), ("rl.assumption_scenarios", bool(cfg.rl.assumption_scenarios))):
        if on and (cfg.controller.sigma_assumption != "accurate" or cfg.disturbance.name == "none"):
            raise UserError(f"{key}: replaces the accurate assumption, so it needs noise and controller.sigma_assumption=accurate "
                            f"(got disturbance={cfg.disturbance.name}, controller.sigma_assumption={cfg.controller.sigma_assumption})")


def check_kappa_schedule(cfg: AppConfig) -> None:
    """``rl.kappa_schedule``: spans [s_start, s_end) with 0 <= s_start < s_end (m) of the run's own track, and a
    kappa in the agent's range."""
    schedule = cfg.rl.kappa_schedule
    if not schedule.spans:
        return
    if schedule.track != cfg.track.name:
        raise UserError(f"rl.kappa_schedule: placed on track '{schedule.track}', but the run is on '{cfg.track.name}' "
                        "(expected a schedule of the run's track)")
    for span in schedule.spans:
        numeric = isinstance(span, (list, tuple)) and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in span)
        if not numeric or len(span) != 2 or not all(np.isfinite(span)) or not 0 <= span[0] < span[1]:
            raise UserError(f"rl.kappa_schedule.spans: expected [s_start, s_end] with 0 <= s_start < s_end (m), got {span}")
    if not 0 <= schedule.kappa <= KAPPA_MAX:
        raise UserError(f"rl.kappa_schedule.kappa: expected a kappa in [0, {KAPPA_MAX:g}], got {schedule.kappa:g}")


def fixed_assumptions(cfg: AppConfig) -> list[list[float]]:
    """The fixed sigma_w of each of ``rl.assumption_scenarios``: scenarios that fix the SNMPC's assumption
    under the training's own noise, each drawn with probability ``rl.assumption_scenario_share`` in [0, 1]."""
    names, share = list(cfg.rl.assumption_scenarios), cfg.rl.assumption_scenario_share
    if not 0.0 <= share <= 1.0:
        raise UserError(f"rl.assumption_scenario_share: expected a probability in [0, 1], got {share}")
    fixed = []
    for name in names:
        try:
            under = with_scenario(cfg, name)
        except UserError as e:  # an unknown name, said with the key that holds it
            raise UserError(f"rl.assumption_scenarios: {e}") from None
        if under.controller.sigma_assumption != "fixed" or under.disturbance.name != cfg.disturbance.name:
            raise UserError(f"rl.assumption_scenarios: scenario '{name}' must fix the SNMPC's sigma_w under the training's noise "
                            f"(disturbance={cfg.disturbance.name}); it has controller.sigma_assumption={under.controller.sigma_assumption}, "
                            f"disturbance={under.disturbance.name}")
        fixed.append(list(under.controller.mpc.sigma_w))
    return fixed


def track_source(cfg: AppConfig) -> Callable[[np.random.Generator], Track] | None:
    """The draw of an episode's track for ``rl.tracks`` (named tracks loaded once, ``random`` drawn anew
    each episode with the planning ggv), or None for the config's track alone."""
    names = list(cfg.rl.tracks)
    if not names:
        return None
    ggv = planning_ggv(cfg)
    fixed = {n: build_track(dataclasses.replace(cfg, track=dataclasses.replace(cfg.track, name=n))) for n in names if n != RANDOM}

    def draw(rng: np.random.Generator) -> Track:
        name = names[int(rng.integers(len(names)))]
        if name != RANDOM:
            return fixed[name]
        return layout_track(random_layout(rng, RANDOM), ggv)

    return draw


def evaluation_config(cfg: AppConfig) -> AppConfig:
    """An evaluation runs ``sim.duration_s`` from the configured start on ``track.name``, never truncated early."""
    rl = dataclasses.replace(cfg.rl, time_limit_s=cfg.sim.duration_s, truncate_on_infeasible=False, random_start=False, stop_at_lap=False,
                             tracks=[])
    return dataclasses.replace(cfg, rl=rl)


def rl_overrides(overrides: list[str] | None = None) -> list[str]:
    """The defaults of training: the SNMPC under the paper noise on monteblanco, then ``overrides``."""
    return ["controller=snmpc", "disturbance=paper", *(overrides or [])]


def make_env(overrides: list[str] | None = None, **_: object) -> AsnmpcEnv:
    """``gymnasium.make("asnmpc/ASNMPC-v0", overrides=["adapt=kappa", ...])``."""
    cfg, _node = compose_config(rl_overrides(overrides))
    return build_env(cfg)


if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point=make_env, disable_env_checker=True)
