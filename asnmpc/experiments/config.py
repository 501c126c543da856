"""The config schema (structured dataclasses) and its composition from ``conf/`` with Hydra's compose API.

An unknown key or a value of the wrong type is one ``UserError``, never a traceback.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Optional

from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from hydra.errors import HydraException
from omegaconf import OmegaConf
from omegaconf.errors import OmegaConfBaseException

from asnmpc.errors import UserError
from asnmpc.paths import CONF_DIR
from asnmpc.sim.simulator import SimSettings
from asnmpc.vehicle.params import VehicleParams


@dataclass
class TrackConfig:
    """``name``: a built-in or imported track, or a file path; ``v_top_mps`` caps the reference speed."""

    name: str = "monteblanco"
    v_top_mps: Optional[float] = None


@dataclass
class DisturbanceConfig:
    """State-estimation noise: sigma ranges [lo, hi] per key (xy m, psi rad, v_lon m/s, v_lat m/s,
    psi_dot rad/s, delta_f rad), re-drawn every ``period_s`` seconds."""

    name: str = "none"
    period_s: float = 30.0
    sigma: dict[str, Any] = field(default_factory=dict)


@dataclass
class SimConfig(SimSettings):
    """Loop settings plus ``plant``: vehicle parameters that differ in the simulated plant (model mismatch)."""

    plant: dict[str, float] = field(default_factory=dict)


@dataclass
class ControllerConfig:
    """Which controller runs, and its settings (baseline: pure pursuit + PI)."""

    name: str = "baseline"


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
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    paths: PathsConfig = field(default_factory=PathsConfig)
    seed: int = 0
    tag: str = ""


def _one_line(e: Exception) -> str:
    """The exception's message folded onto one line, without Hydra's pointer to HYDRA_FULL_ERROR."""
    lines = [ln.strip() for ln in str(e).strip().splitlines() if ln.strip() and "HYDRA_FULL_ERROR" not in ln]
    lines = [ln for ln in lines if not ln.startswith(("full_key:", "object_type=", "reference_type="))]
    return " ".join(lines).split(" Config search path")[0] or type(e).__name__


def compose_config(overrides: list[str]) -> tuple[AppConfig, Any]:
    """Compose ``conf/config.yaml`` with ``overrides`` and validate it against ``AppConfig``.

    Returns the typed config and the resolved OmegaConf node (for writing ``config.yaml``).
    """
    GlobalHydra.instance().clear()
    try:
        with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
            raw = compose("config", overrides=list(overrides))
        node = OmegaConf.merge(OmegaConf.structured(AppConfig), raw)
        OmegaConf.resolve(node)
        typed = OmegaConf.to_object(node)
    except (HydraException, OmegaConfBaseException, ValueError) as e:
        raise UserError(f"config: {_one_line(e)}") from None
    finally:
        GlobalHydra.instance().clear()
    return typed, node


def to_yaml(node: Any) -> str:
    return OmegaConf.to_yaml(node)
