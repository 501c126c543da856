"""``asnmpc train``: a run folder with the config, the PPO policy, its layout, curves and checkpoints."""

from __future__ import annotations

import dataclasses
import functools
import json
import sys
from pathlib import Path

from asnmpc.atomic import write_text_atomic
from asnmpc.errors import UserError
from asnmpc.experiments.build import runs_root
from asnmpc.experiments.config import AppConfig, load_config, to_yaml
from asnmpc.experiments.plots import learning_curve
from asnmpc.experiments.rl_env import build_env
from asnmpc.experiments.rundir import collect_meta, persistent_run_folder, write_provenance
from asnmpc.rl.policy import write_layout
from asnmpc.rl.train import train


def ppo_kwargs(cfg: AppConfig) -> dict:
    p = cfg.ppo
    return {
        "learning_rate": p.learning_rate, "n_steps": p.n_steps, "batch_size": p.batch_size, "n_epochs": p.n_epochs,
        "gamma": p.gamma, "gae_lambda": p.gae_lambda, "clip_range": p.clip_range, "ent_coef": p.ent_coef,
        "policy_kwargs": {"net_arch": list(p.net_arch)},
    }


def run_training(cfg: AppConfig, node, overrides: list[str], n_envs: int, resume: Path | None = None, show: bool = True,
                 total_steps: int | None = None) -> Path:
    """Train in a new folder, or continue the one given by ``resume`` with its own config.

    ``total_steps`` raises the target of a resumed training (a training continued over sessions).
    """
    if resume is not None:
        resume = Path(resume)
        if not (resume / "config.yaml").is_file():
            raise UserError(f"--resume {resume}: not a training run folder (no config.yaml)")
        cfg, node = load_config(resume / "config.yaml")
        if total_steps is not None:
            cfg = dataclasses.replace(cfg, ppo=dataclasses.replace(cfg.ppo, total_steps=total_steps))
        folder = resume
    else:
        if cfg.ppo.total_steps < 1:
            raise UserError(f"ppo.total_steps: expected >= 1, got {cfg.ppo.total_steps}")
        if n_envs < 1:
            raise UserError(f"--n-envs: expected >= 1, got {n_envs}")
        probe = build_env(cfg)  # fail on bad input before a folder exists; also gives the layout
        folder = persistent_run_folder(runs_root(cfg), "train", Path(cfg.track.name).stem, cfg.adapt.mode, cfg.tag)
        write_provenance(folder, to_yaml(node), overrides, collect_meta({"seed": cfg.seed, "eval_seed": 12345}, sys.argv))
        write_layout(folder, probe.layout())
        write_text_atomic(folder / "train.json", json.dumps({"n_envs": n_envs}))
    n_envs = json.loads((folder / "train.json").read_text())["n_envs"] if resume is not None else n_envs
    make_env = functools.partial(build_env, dataclasses.replace(cfg))
    try:
        train(folder, make_env, n_envs, cfg.ppo.total_steps, ppo_kwargs(cfg), cfg.seed, cfg.ppo.checkpoint_every, cfg.ppo.eval_every,
              resume=resume is not None, show=show)
    finally:
        learning_curve(folder, folder / "learning_curve.png")
    return folder
