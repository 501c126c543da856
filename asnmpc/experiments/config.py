"""The config schema (structured dataclasses) and its composition from ``conf/`` with Hydra's compose API.

An unknown key or a value of the wrong type is one ``UserError``, never a traceback.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional

from hydra import compose, initialize_config_dir
from hydra.core.config_store import ConfigStore
from hydra.core.global_hydra import GlobalHydra
from hydra.errors import HydraException
from omegaconf import OmegaConf
from omegaconf.errors import OmegaConfBaseException

from asnmpc.control.settings import MpcSettings
from asnmpc.errors import UserError
from asnmpc.rl.env import EnvSettings
from asnmpc.rl.oracle import OracleSettings
from asnmpc.rl.imitation import DaggerSettings
from asnmpc.paths import CONF_DIR
from asnmpc.sim.sigma_estimator import EstimatorSettings
from asnmpc.sim.simulator import SimSettings
from asnmpc.vehicle.params import VehicleParams


@dataclass
class TrackConfig:
    """``name``: a built-in or imported track, or a file path; ``v_top_mps`` caps the reference speed.

    A computed speed profile plans with the vehicle's ggv scaled by ``accel_scale``, ``brake_scale``
    and ``lateral_scale``. The defaults follow the real TUM Monteblanco race line, which brakes at
    0.77 of the ggv (-2.69 of -3.5 m/s^2) and keeps the combined h at or below about 0.9 (p95 0.91):
    a line planned at the full lateral limit leaves a robustified SNMPC no margin, so it falls behind
    the reference and cuts corners (max |e_lat| 5.4 m against 2.6 m at 0.9, ``paper`` noise).
    """

    name: str = "monteblanco"
    v_top_mps: Optional[float] = None
    accel_scale: float = 1.0
    brake_scale: float = 0.77
    lateral_scale: float = 0.9


@dataclass
class DisturbanceConfig:
    """State-estimation noise: sigma ranges [lo, hi] per key (xy m, psi rad, v_lon m/s, v_lat m/s,
    psi_dot rad/s, delta_f rad), re-drawn every ``period_s`` seconds."""

    name: str = "none"
    period_s: float = 30.0
    sigma: dict[str, Any] = field(default_factory=dict)


@dataclass
class SimConfig(SimSettings):
    """Loop settings plus ``plant``: vehicle parameters that differ in the simulated plant (model mismatch).
    ``name``: the preset, ``paper`` (the authors' loop) or ``strict``."""

    name: str = "paper"
    plant: dict[str, float] = field(default_factory=dict)


@dataclass
class ControllerConfig:
    """Which controller runs (``baseline``, ``nmpc``, ``snmpc``) and the MPC's settings.

    ``sigma_assumption``: ``accurate`` makes the SNMPC assume the simulated sigmas of v_lon, v_lat and
    psi_dot (updated whenever the noise re-draws them), ``fixed`` keeps ``mpc.sigma_w``, ``estimated``
    assumes the online estimate (``estimator=innovation``), with ``mpc.sigma_w`` until it is ready.
    """

    name: str = "baseline"
    sigma_assumption: str = "accurate"
    mpc: MpcSettings = field(default_factory=MpcSettings)


@dataclass
class AdaptConfig:
    """Which SNMPC parameters the agent adapts: ``both`` (kappa and the UPH), ``kappa``, ``uph`` or
    ``none`` (the static SNMPC). A parameter it does not adapt keeps ``controller.mpc.kappa`` or
    ``controller.mpc.n_u``; one it adapts starts each episode there (in force and observed until the
    agent's first action)."""

    mode: str = "both"


@dataclass
class PpoConfig:
    """Stable-Baselines3 PPO hyperparameters and the training schedule."""

    name: str = "default"
    learning_rate: float = 7e-4
    n_steps: int = 512
    batch_size: int = 64
    n_epochs: int = 10
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.0
    net_arch: list[int] = field(default_factory=lambda: [64, 64])
    total_steps: int = 20_000  # rounded up to whole rollouts of n_steps x workers
    checkpoint_every: int = 1_000
    eval_every: int = 2_000
    eval_episodes: int = 3  # deterministic full-length episodes per evaluation, in parallel, on the same seeds each time
    # The scenarios (conf/scenario) of the evaluation episodes, in turn: e.g. the inaccurate ones for an agent trained
    # under wrong assumptions. Empty: the training's own noise and assumption.
    eval_scenarios: list[str] = field(default_factory=list)
    # The selection score (rl/selection.py: SelectionScore), m: the mean max |e_lat| plus these per early-stopped
    # episode and per interval with a true-h violation or an infeasible call (0: not counted), over the episodes.
    eval_early_stop_penalty_m: float = 10.0
    eval_violation_penalty_m: float = 0.0
    eval_infeasible_penalty_m: float = 0.0
    # Or rank by the mean episode return (the paper's reward, which weighs violations and infeasible calls itself):
    # ``return``; the default ``e_lat`` is the score above.
    eval_score: str = "e_lat"
    # Keep every evaluated policy as ``evaluated/<steps>.zip`` (about 0.3 MB each), so that a selection can
    # afterwards run on more seeds (``eval --first-seed``) than the few episodes that pick ``best.zip``.
    keep_evaluated: bool = False
    # Raise the fixed values' actions (controller.mpc kappa, n_u) in the untrained policy by this logit, so
    # that exploration starts at the static SNMPC. Measured (both, 8,192 steps, 3 evaluation seeds): 1.42 m
    # with 2, 2.48 m with 0 (sSNMPC 1.425 m).
    init_logit: float = 2.0
    # Start a new training from this policy's weights instead (a shipped agent's name, e.g. both, or a
    # policy .zip with the environment's layout and ppo.net_arch); its optimizer starts afresh. Empty: none.
    init_policy: str = ""


@dataclass
class AlgoConfig(DaggerSettings):
    """How ``asnmpc train`` learns (the ``algo`` group): ``ppo`` (with the ``ppo`` group's settings) or ``dagger``, the
    imitation of the oracle (``oracle.*`` its grid, noise and objective) for the ``both`` agent, with the rounds and
    the fit of ``DaggerSettings`` (``rl/imitation.py``)."""

    name: str = "ppo"


@dataclass
class PathsConfig:
    """Output and data folders; empty means the default (``runs/`` in the repo, the user data folder)."""

    runs_dir: str = ""
    tracks_dir: str = ""
    cache_dir: str = ""


@dataclass
class AppConfig:
    track: TrackConfig = field(default_factory=TrackConfig)
    vehicle: VehicleParams = field(default_factory=VehicleParams)
    disturbance: DisturbanceConfig = field(default_factory=DisturbanceConfig)
    sim: SimConfig = field(default_factory=SimConfig)
    estimator: EstimatorSettings = field(default_factory=EstimatorSettings)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    adapt: AdaptConfig = field(default_factory=AdaptConfig)
    rl: EnvSettings = field(default_factory=EnvSettings)
    ppo: PpoConfig = field(default_factory=PpoConfig)
    algo: AlgoConfig = field(default_factory=AlgoConfig)
    oracle: OracleSettings = field(default_factory=OracleSettings)  # the asnmpc-oracle controller's grid and scores
    paths: PathsConfig = field(default_factory=PathsConfig)
    seed: int = 0
    tag: str = ""
    scenario: str = ""  # the name of the selected ``scenario`` group option, if any


def _one_line(e: BaseException) -> str:
    """The exception's message and its causes folded onto one line, without Hydra's debugging hints."""
    parts = []
    while e is not None:
        lines = [ln.strip() for ln in str(e).strip().splitlines() if ln.strip() and "HYDRA_FULL_ERROR" not in ln]
        lines = [ln for ln in lines if not ln.startswith(("full_key:", "object_type=", "reference_type="))]
        text = " ".join(lines).split(" Config search path")[0]
        if text and text not in parts and "$VALUE" not in text:
            parts.append(text)
        e = e.__cause__ or e.__context__
    return ": ".join(parts) or "invalid config"


def _unknown_keys(node: Any, schema: type, prefix: str = "") -> list[str]:
    """Keys of ``node`` (a plain container) that the dataclass ``schema`` does not declare."""
    fields = {f.name: f for f in dataclasses.fields(schema)}
    out = []
    for key, value in node.items():
        if key not in fields:
            out.append(f"{prefix}{key}")
            continue
        sub = fields[key].default_factory if fields[key].default_factory is not dataclasses.MISSING else None
        sub_type = type(sub()) if sub is not None else None
        if isinstance(value, dict) and sub_type is not None and dataclasses.is_dataclass(sub_type):
            out += _unknown_keys(value, sub_type, f"{prefix}{key}.")
    return out


def compose_config(overrides: list[str]) -> tuple[AppConfig, Any]:
    """Compose ``conf/config.yaml`` with ``overrides`` and validate it against ``AppConfig``.

    Returns the typed config and the resolved OmegaConf node (for writing ``config.yaml``): copies of the
    ones composed first for the same overrides in this process (a composition takes about 0.4 s; a study
    composes each job's config before it runs and again in the job).
    """
    return copy.deepcopy(_composed(tuple(overrides)))


@functools.lru_cache(maxsize=256)
def _composed(overrides: tuple[str, ...]) -> tuple[AppConfig, Any]:
    GlobalHydra.instance().clear()
    # The schema is the base of conf/config.yaml, so every typed key can be overridden without '+'.
    ConfigStore.instance().store(name="asnmpc_schema", node=AppConfig)
    try:
        with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
            raw = compose("config", overrides=list(overrides))
        unknown = _unknown_keys(OmegaConf.to_container(raw), AppConfig)
        if unknown:
            raise UserError(f"config: unknown key{'s' if len(unknown) > 1 else ''} {', '.join(unknown)}")
        node = OmegaConf.merge(OmegaConf.structured(AppConfig), raw)
        OmegaConf.resolve(node)
        typed = OmegaConf.to_object(node)
    except (HydraException, OmegaConfBaseException, ValueError) as e:
        raise UserError(f"config: {_one_line(e)}") from None
    finally:
        GlobalHydra.instance().clear()
    return typed, node


def override_keys(overrides: list[str]) -> set[str]:
    """The config keys that Hydra overrides set (``+key=v``, ``++key=v`` and ``key=v`` alike)."""
    return {o.split("=", 1)[0].lstrip("+~") for o in overrides if "=" in o}


def check_effective(cfg: AppConfig, overrides: list[str], what: str) -> None:
    """An override of an SNMPC parameter (kappa, n_u, sigma_w, the sigma assumption) on a controller
    without PCE samples cannot take effect: a ``UserError`` naming the run (``what``). Where an agent
    adapts kappa or n_u, ``controller.mpc`` holds the values in force, and observed, until its first action."""
    keys = override_keys(overrides)
    if cfg.controller.name == "snmpc":
        return
    unused = sorted(k for k in ("controller.mpc.kappa", "controller.mpc.n_u", "controller.mpc.sigma_w", "controller.sigma_assumption") if k in keys)
    if unused:
        raise UserError(f"{unused[0]}: cannot take effect on {what}: the {cfg.controller.name} controller has no PCE samples (expected controller=snmpc)")


def load_config(path: Path) -> tuple[AppConfig, Any]:
    """A resolved ``config.yaml`` of a run folder, validated against the schema."""
    try:
        raw = OmegaConf.load(path)
        unknown = _unknown_keys(OmegaConf.to_container(raw), AppConfig)
        if unknown:
            raise UserError(f"{path}: unknown keys {', '.join(unknown)}")
        node = OmegaConf.merge(OmegaConf.structured(AppConfig), raw)
        return OmegaConf.to_object(node), node
    except FileNotFoundError:
        raise UserError(f"{path}: not found (expected a run folder's config.yaml)") from None
    except (OmegaConfBaseException, ValueError) as e:
        raise UserError(f"{path}: {_one_line(e)}") from None


def to_yaml(node: Any) -> str:
    return OmegaConf.to_yaml(node)
