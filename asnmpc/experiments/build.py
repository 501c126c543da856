"""Builders: turn a composed ``AppConfig`` into tracks, plants, noise and controllers."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from asnmpc.experiments.config import AppConfig, DisturbanceConfig
from asnmpc.control.baseline import PurePursuitPI
from asnmpc.control.base import Controller
from asnmpc.control.mpc import Mpc
from asnmpc.native import NativeBuild
from asnmpc.errors import UserError, check_choice
from asnmpc.paths import cache_home, data_home, runs_home
from asnmpc.sim.disturbance import SIGMA_W_KEYS, NoiseProcess, SigmaRanges
from asnmpc.sim.sigma_estimator import InnovationEstimator
from asnmpc.sim.simulator import ClosedLoop
from asnmpc.track.library import TrackLibrary
from asnmpc.track.track import Track
from asnmpc.vehicle.ggv import Ggv
from asnmpc.vehicle.params import VehicleParams

CONTROLLERS = ("baseline", "nmpc", "snmpc")
ASSUMPTIONS = ("accurate", "fixed", "estimated")


def runs_root(cfg: AppConfig) -> Path:
    return Path(cfg.paths.runs_dir) if cfg.paths.runs_dir else runs_home()


def cache_dir(cfg: AppConfig) -> Path:
    return Path(cfg.paths.cache_dir) if cfg.paths.cache_dir else cache_home()


def solver_cache(cfg: AppConfig) -> Path:
    """Where the compiled solvers and loop functions are kept."""
    return cache_dir(cfg) / "solvers"


def track_library(cfg: AppConfig) -> TrackLibrary:
    return TrackLibrary(Path(cfg.paths.tracks_dir) if cfg.paths.tracks_dir else data_home() / "tracks")


def planning_ggv(cfg: AppConfig) -> Ggv:
    """The ggv that computed speed profiles plan with: the vehicle's, scaled per ``track`` config."""
    t, g = cfg.track, cfg.vehicle.ggv
    for key in ("accel_scale", "brake_scale", "lateral_scale"):
        val = getattr(t, key)
        if not 0 < val <= 1:
            raise UserError(f"track.{key}: expected a value in (0, 1], got {val}")
    return Ggv(dataclasses.replace(
        g,
        ax_max_low_mps2=g.ax_max_low_mps2 * t.accel_scale, ax_max_high_mps2=g.ax_max_high_mps2 * t.accel_scale,
        ax_min_low_mps2=g.ax_min_low_mps2 * t.brake_scale, ax_min_high_mps2=g.ax_min_high_mps2 * t.brake_scale,
        ay_max_mps2=g.ay_max_mps2 * t.lateral_scale,
    ))


def build_track(cfg: AppConfig) -> Track:
    return track_library(cfg).load(cfg.track.name, planning_ggv(cfg), cfg.track.v_top_mps)


def build_plant(cfg: AppConfig) -> VehicleParams:
    """The simulated vehicle: the config's vehicle with ``sim.plant`` overrides (top-level fields)."""
    known = {f.name for f in dataclasses.fields(VehicleParams)}
    unknown = set(cfg.sim.plant) - known
    if unknown:
        raise UserError(f"sim.plant: unknown vehicle parameters {sorted(unknown)}")
    return dataclasses.replace(cfg.vehicle, **cfg.sim.plant)


def sigma_ranges(d: DisturbanceConfig) -> SigmaRanges:
    """The config's sigma ranges, each checked to be a pair of numbers."""
    out = {}
    for k, v in d.sigma.items():
        try:
            out[k] = tuple(float(x) for x in v)
        except (TypeError, ValueError):
            raise UserError(f"disturbance.sigma.{k}: expected a range [lo, hi] of numbers, got {v}") from None
    return SigmaRanges(out)


def noise_free(cfg: AppConfig) -> bool:
    """Whether the disturbance config has no noise (no sigma range, or every upper bound 0)."""
    return sigma_ranges(cfg.disturbance).noise_free


def build_noise(cfg: AppConfig, seed: int) -> NoiseProcess | None:
    """The noise process of the disturbance config, or None for a noise-free run."""
    ranges = sigma_ranges(cfg.disturbance)
    cfg.sim.check()
    if cfg.disturbance.period_s <= 0:
        raise UserError(f"disturbance.period_s: expected > 0, got {cfg.disturbance.period_s}")
    if ranges.noise_free:
        return None
    n_steps = int(round(cfg.sim.duration_s / cfg.sim.dt))
    return NoiseProcess(ranges, n_steps, cfg.sim.dt, cfg.disturbance.period_s, seed)


def build_controller(cfg: AppConfig) -> Controller:
    """The configured controller; the MPCs predict with ``cfg.vehicle`` (the plant may differ)."""
    name = cfg.controller.name
    if name == "baseline":
        return PurePursuitPI(cfg.vehicle, dt=cfg.sim.dt)
    if name in ("nmpc", "snmpc"):
        check_choice("controller.sigma_assumption", cfg.controller.sigma_assumption, ASSUMPTIONS)
        settings = dataclasses.replace(cfg.controller.mpc, dt_call=cfg.sim.dt)
        return Mpc(cfg.vehicle, settings, solver_cache(cfg), stochastic=(name == "snmpc"))
    raise UserError(f"unknown controller '{name}' (known: {', '.join(CONTROLLERS)})")


def sigma_listener(cfg: AppConfig, controller: Controller):
    """For an SNMPC with the accurate assumption: a callback that sets its sigma_w from the noise's sigmas."""
    if not isinstance(controller, Mpc) or not controller.stochastic or cfg.controller.sigma_assumption != "accurate":
        return None
    return lambda sig: controller.set_params(sigma_w=[sig[k] for k in SIGMA_W_KEYS])


def build_sigma_estimator(cfg: AppConfig) -> InnovationEstimator | None:
    """The configured online noise estimate (predicting with the config's vehicle), or None for ``estimator=none``."""
    cfg.estimator.check(cfg.sim.dt)
    if cfg.estimator.name == "none":
        return None
    return InnovationEstimator(cfg.vehicle, cfg.estimator, cfg.sim.dt, cfg.sim.substeps, loop_build(cfg))


def estimate_listener(cfg: AppConfig, controller: Controller):
    """For an SNMPC with the estimated assumption: a callback that sets its sigma_w from the estimate
    (None: back to ``controller.mpc.sigma_w``, at the start of a run)."""
    if cfg.controller.sigma_assumption != "estimated" or not isinstance(controller, Mpc) or not controller.stochastic:
        return None
    if cfg.estimator.name == "none":
        raise UserError("controller.sigma_assumption=estimated: expected an estimator (estimator=innovation), got estimator=none")
    prior = list(cfg.controller.mpc.sigma_w)
    return lambda sig: controller.set_params(sigma_w=prior if sig is None else [sig[k] for k in SIGMA_W_KEYS])


def loop_build(cfg: AppConfig) -> NativeBuild:
    """How the closed loop compiles its own work (the plant's step, the projection, the moving average, the noise
    estimate's prediction): into the solver cache, when ``controller.mpc.compile`` says so."""
    return NativeBuild(solver_cache(cfg), enabled=cfg.controller.mpc.compile)


def build_loop(cfg: AppConfig, controller: Controller) -> ClosedLoop:
    """The closed loop of ``cfg`` around ``controller``: its track, plant and noise (its own work compiled, ``loop_build``), the sigma
    hooks, the online noise estimate, and the planner re-timing for the config's (nominal) vehicle."""
    return ClosedLoop(build_track(cfg), build_plant(cfg), controller, cfg.sim, build_noise(cfg, cfg.seed), sigma_listener(cfg, controller), cfg.vehicle,
                      build_sigma_estimator(cfg), estimate_listener(cfg, controller), loop_build(cfg))
