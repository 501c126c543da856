"""The scenario group (``conf/scenario``): its options, the override that selects one, and a loaded
config put under one."""

from __future__ import annotations

import dataclasses

import yaml

from asnmpc.errors import UserError
from asnmpc.experiments.config import AppConfig, compose_config
from asnmpc.paths import CONF_DIR, group_options


def scenarios() -> list[str]:
    """The scenario group's options (``conf/scenario/*.yaml``)."""
    return group_options("scenario")


def scenario_overrides(name: str) -> list[str]:
    """The override that selects scenario ``name`` (noise preset and SNMPC assumption, ``conf/scenario``)."""
    if name not in scenarios():
        raise UserError(f"unknown scenario '{name}' (known: {', '.join(scenarios())})")
    return [f"scenario={name}"]


def with_scenario(cfg: AppConfig, name: str) -> AppConfig:
    """``cfg`` under scenario ``name``, as composing it would set it: its name, its noise (``disturbance``)
    and the SNMPC's assumption (``controller.sigma_assumption``, and ``controller.mpc.sigma_w`` where the
    scenario fixes it). For a config that was loaded rather than composed, e.g. a resumed training's."""
    scenario, _ = compose_config(scenario_overrides(name))
    data = yaml.safe_load((CONF_DIR / "scenario" / f"{name}.yaml").read_text()) or {}
    controller = data.get("controller", {})
    unknown = ({*data} - {"defaults", "scenario", "controller"}) | ({*controller} - {"sigma_assumption", "mpc"}) | (
        {*controller.get("mpc", {})} - {"sigma_w"}) | {k for d in data.get("defaults", []) for k in d if k != "override /disturbance"}
    if unknown:
        raise ValueError(f"conf/scenario/{name}.yaml sets {sorted(unknown)}, which with_scenario does not apply")
    mpc = cfg.controller.mpc
    if "sigma_w" in controller.get("mpc", {}):
        mpc = dataclasses.replace(mpc, sigma_w=list(scenario.controller.mpc.sigma_w))
    return dataclasses.replace(cfg, scenario=scenario.scenario, disturbance=scenario.disturbance,
                               controller=dataclasses.replace(cfg.controller, sigma_assumption=scenario.controller.sigma_assumption, mpc=mpc))
