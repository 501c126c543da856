"""``asnmpc train``: a run folder with the config, the PPO policy, its layout, curves and checkpoints."""

from __future__ import annotations

import dataclasses
import functools
import json
import os
import sys
from pathlib import Path

from asnmpc.atomic import write_text_atomic
from asnmpc.errors import Interrupted, UserError, WorkerLost, check_choice, read_json
from asnmpc.experiments.agents import AGENTS_DIR, policy_files, shipped_policy
from asnmpc.experiments.build import runs_root
from asnmpc.experiments.config import AppConfig, load_config, to_yaml
from asnmpc.analysis.plots import learning_curve
from asnmpc.experiments.env_factory import build_env, evaluation_config
from asnmpc.experiments.scenarios import with_scenario
from asnmpc.experiments.rundir import collect_meta, persistent_run_folder, write_provenance
from asnmpc.rl.checkpoint import save_model_atomic
from asnmpc.rl.imitation import DaggerSettings, dagger
from asnmpc.rl.oracle import Oracle
from asnmpc.rl.policy import load_model, load_policy, widened_params, write_layout
from asnmpc.rl.ppo import check_train_executor, new_model, train
from asnmpc.rl.profile import TrainProfile
from asnmpc.rl.selection import EVALUATED_DIR, SCORES, SelectionScore
from asnmpc.rl.spaces import ADAPTED

EVAL_SEED = 12345
ALGOS = ("ppo", "dagger")  # conf/algo


def ppo_kwargs(cfg: AppConfig) -> dict:
    p = cfg.ppo
    return {
        "learning_rate": p.learning_rate, "n_steps": p.n_steps, "batch_size": p.batch_size, "n_epochs": p.n_epochs,
        "gamma": p.gamma, "gae_lambda": p.gae_lambda, "clip_range": p.clip_range, "ent_coef": p.ent_coef,
        "policy_kwargs": {"net_arch": list(p.net_arch)},
    }


def initial_policy(init_policy: str, layout: dict, net_arch: list[int]) -> dict:
    """The parameters of the policy that ``ppo.init_policy`` names (a shipped agent, e.g. ``both``, or a policy
    file), once its layout and hidden layers ``net_arch`` are those of the training. A training that observes
    more (fields appended to the policy's, e.g. ``rl.observe_estimate``) starts from it with zero weights on
    them: from the same policy. One that also chooses the estimate (``rl.choose_estimate``) starts with that choice
    even."""
    path = shipped_policy(init_policy) if (AGENTS_DIR / init_policy).is_dir() else Path(init_policy)
    if not path.is_file():
        raise UserError(f"ppo.init_policy={init_policy}: no such agent or policy file (agents: "
                        f"{', '.join(sorted(d.name for d in AGENTS_DIR.iterdir() if d.is_dir()))})")
    model = load_policy(path, layout, appended=True)
    n_extra = len(layout["observation"]) - model.observation_space.shape[0]
    n_extra_logits = sum(layout["action"]["nvec"]) - model.policy.action_net.out_features
    if list(model.policy_kwargs.get("net_arch", [])) != list(net_arch):
        raise UserError(f"ppo.init_policy={init_policy}: its hidden layers are {model.policy_kwargs.get('net_arch')}, "
                        f"expected ppo.net_arch {list(net_arch)}")
    return widened_params(model, n_extra, n_extra_logits)


def selection_score(cfg: AppConfig) -> SelectionScore:
    """The score that picks ``best.zip``: ``ppo.eval_score`` with ``ppo``'s penalties; a negative penalty or an
    unknown score is a ``UserError``."""
    p = cfg.ppo
    penalties = {"eval_early_stop_penalty_m": p.eval_early_stop_penalty_m, "eval_violation_penalty_m": p.eval_violation_penalty_m,
                 "eval_infeasible_penalty_m": p.eval_infeasible_penalty_m}
    for key, value in penalties.items():
        if value < 0:
            raise UserError(f"ppo.{key}: expected >= 0 (m), got {value}")
    check_choice("ppo.eval_score", p.eval_score, SCORES)
    return SelectionScore(*penalties.values(), by=p.eval_score)


def evaluation_configs(cfg: AppConfig) -> list[AppConfig]:
    """The config of each of the ``ppo.eval_episodes`` selection episodes: the training's own noise and
    assumption (``evaluation_config``), or with ``ppo.eval_scenarios`` those scenarios in turn (their noise and
    fixed or accurate assumption, no assumption factor or scenarios), e.g. the inaccurate ones that a robust agent is judged
    on; the episodes' seeds follow each other from ``EVAL_SEED``."""
    base = evaluation_config(cfg)
    names = list(cfg.ppo.eval_scenarios)
    if not names:
        return [base] * cfg.ppo.eval_episodes
    plain = dataclasses.replace(base, rl=dataclasses.replace(base.rl, assumption_factor=[], assumption_scenarios=[]))
    try:
        per_scenario = {name: with_scenario(plain, name) for name in names}
    except UserError as e:  # an unknown name (scenarios.scenario_overrides), said with the key that holds it
        raise UserError(f"ppo.eval_scenarios: {e}") from None
    return [per_scenario[names[i % len(names)]] for i in range(cfg.ppo.eval_episodes)]


def whole_rollouts(total_steps: int, n_steps: int, n_envs: int) -> int:
    """``total_steps`` rounded up to whole rollouts: PPO collects ``n_steps`` on each of ``n_envs`` workers."""
    rollout = n_steps * n_envs
    return -(-total_steps // rollout) * rollout


def run_training(cfg: AppConfig, node, overrides: list[str], n_envs: int | None, resume: Path | None = None, show: bool = True,
                 total_steps: int | None = None, say=print, executor: str = "local", address: str | None = None,
                 profile: TrainProfile | None = None, resume_from: str = "last") -> Path:
    """Train in a new folder, or continue the one given by ``resume`` with its own config, from its checkpoint
    ``resume_from`` (``last``, or ``previous``: the one saved before it).

    ``total_steps`` raises the target of a resumed training (a training continued later). The
    target is rounded up to whole rollouts, and ``say`` is told when it is. ``executor`` (local, ray) and
    ``address`` say where the environment workers run; a worker that dies stops the training with a
    ``WorkerLost`` that names the checkpoint to resume from. ``profile`` is told where the time goes (``bench --train``).
    """
    check_train_executor(executor)
    if resume is not None:
        resume = Path(resume)
        if not (resume / "config.yaml").is_file() or not (resume / "train.json").is_file():
            raise UserError(f"--resume {resume}: not a training run folder (expected config.yaml and train.json in it)")
        cfg, node = load_config(resume / "config.yaml")
        if total_steps is not None:
            cfg = dataclasses.replace(cfg, ppo=dataclasses.replace(cfg.ppo, total_steps=total_steps))
    check_choice("algo.name", cfg.algo.name, ALGOS)
    if cfg.algo.name == "dagger":
        return run_dagger(cfg, node, overrides, resume, show, say)
    if resume is not None:
        folder = resume
        before = read_json(folder / "train.json", "n_envs")["n_envs"]
        n_envs = before if n_envs is None else n_envs
    elif n_envs is None and executor == "ray":
        from asnmpc.rl.ray_vec_env import cluster_cpus

        n_envs = cluster_cpus(address)
    elif n_envs is None:
        n_envs = os.cpu_count() or 1
    if n_envs < 1:
        raise UserError(f"--n-envs: expected >= 1, got {n_envs}")
    if executor == "ray":  # Ray installed, reachable and with a CPU per worker, before a folder is written
        from asnmpc.rl.ray_vec_env import connect_workers

        connect_workers(n_envs, address)
    if resume is None:
        probe = build_env(cfg)  # fail on bad input before a folder exists; also gives the layout
        folder = None
    p = cfg.ppo
    for key in ("total_steps", "n_steps", "batch_size", "n_epochs", "checkpoint_every", "eval_episodes"):
        if getattr(p, key) < 1:
            raise UserError(f"ppo.{key}: expected >= 1, got {getattr(p, key)}")
    if p.eval_every < 0:
        raise UserError(f"ppo.eval_every: expected >= 0 (0: no evaluation), got {p.eval_every}")
    score = selection_score(cfg)
    eval_cfgs = evaluation_configs(cfg)  # an unknown ppo.eval_scenarios name fails here, before a folder exists
    if resume is not None and n_envs != before:
        say(f"continuing with {n_envs} worker(s) instead of {before}: from here on the training differs from an uninterrupted one")
        write_text_atomic(folder / "train.json", json.dumps({"n_envs": n_envs}))
    target = whole_rollouts(p.total_steps, p.n_steps, n_envs)
    if target != p.total_steps:
        say(f"training {target} steps: {p.total_steps} rounded up to whole rollouts of {p.n_steps} steps x {n_envs} worker(s)")
    init, init_params = starting_weights(cfg, probe) if resume is None else (None, None)
    if folder is None:
        folder = persistent_run_folder(runs_root(cfg), "train", Path(cfg.track.name).stem, cfg.adapt.mode, cfg.tag)
        write_provenance(folder, to_yaml(node), overrides, collect_meta({"seed": cfg.seed, "eval_seed": EVAL_SEED}, sys.argv))
        write_layout(folder, probe.layout())
        if p.keep_evaluated:  # a kept policy has its layout beside it, as every policy file
            write_layout(folder / EVALUATED_DIR, probe.layout())
        write_text_atomic(folder / "train.json", json.dumps({"n_envs": n_envs}))
    make_env = functools.partial(build_env, cfg)
    eval_envs = [functools.partial(build_env, c) for c in eval_cfgs]
    try:
        train(folder, make_env, n_envs, target, ppo_kwargs(cfg), cfg.seed, p.checkpoint_every, p.eval_every,
              eval_envs, EVAL_SEED, resume=resume is not None, show=show,
              init_logits=init, init_params=init_params, score=score, say=say,
              executor=executor, address=address, keep_evaluated=p.keep_evaluated, profile=profile, resume_from=resume_from,
              **dict(zip(("best_name", "final_name"), policy_files(folder))))
    except WorkerLost as e:
        raise WorkerLost(f"{e}; the training stopped: {_continue_hint(folder)}") from None
    except KeyboardInterrupt:
        raise Interrupted(f"training stopped: {_continue_hint(folder)}") from None
    finally:
        learning_curve(folder, folder / "learning_curve.png")
    return folder


def starting_weights(cfg: AppConfig, env) -> tuple:
    """(init_logits, init_params) of a new training's policy in ``env``: the parameters of ``ppo.init_policy`` when it
    names one, else the logits that raise the static SNMPC's action by ``ppo.init_logit`` (None where neither)."""
    p = cfg.ppo
    if p.init_policy:
        return None, initial_policy(p.init_policy, env.layout(), p.net_arch)
    return (env.codec.logit_offsets(p.init_logit) if p.init_logit != 0.0 else None), None


def dagger_settings(cfg: AppConfig) -> DaggerSettings:
    """``algo.*``, DAgger's settings, each checked to lie in its range."""
    a = cfg.algo
    for key in ("iterations", "episodes", "epochs", "batch_size"):
        if getattr(a, key) < 1:
            raise UserError(f"algo.{key}: expected >= 1, got {getattr(a, key)}")
    for key in ("beta", "decay"):
        if not 0.0 <= getattr(a, key) <= 1.0:
            raise UserError(f"algo.{key}: expected a share in [0, 1], got {getattr(a, key)}")
    if not a.learning_rate > 0:
        raise UserError(f"algo.learning_rate: expected > 0, got {a.learning_rate}")
    return a


def run_dagger(cfg: AppConfig, node, overrides: list[str], resume: Path | None, show: bool = True, say=print) -> Path:
    """``asnmpc train --algo dagger``: the agent (``adapt=both``, ``kappa`` or ``uph``) imitates the oracle
    (``rl/imitation.py``, its grid over what the agent adapts) in a new run folder,
    or goes on in ``resume``. The policy has PPO's network (``ppo.net_arch``), and starts from ``ppo.init_policy`` or
    with ``ppo.init_logit`` at the static SNMPC, as a PPO training does."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    settings = dagger_settings(cfg)
    if not ADAPTED[cfg.adapt.mode]:
        raise UserError(f"--algo dagger: the oracle chooses kappa, n_u or both, so the agent adapts one of them (got adapt={cfg.adapt.mode})")
    env = build_env(cfg)  # bad input fails here and in the oracle's checks, before a folder exists
    oracle = Oracle(env, cfg.oracle, cfg.seed)
    vec = DummyVecEnv([lambda: env])
    if resume is not None:
        folder = resume
        model = load_model(folder / "checkpoints" / "last.zip", "checkpoint", env=vec)
    else:
        model = new_model(vec, cfg.seed, ppo_kwargs(cfg), *starting_weights(cfg, env))
        folder = persistent_run_folder(runs_root(cfg), "train", Path(cfg.track.name).stem, "dagger", cfg.tag)
        write_provenance(folder, to_yaml(node), overrides, collect_meta({"seed": cfg.seed}, sys.argv))
        write_layout(folder, env.layout())
        write_layout(folder / EVALUATED_DIR, env.layout())  # beside each round's policy
        write_text_atomic(folder / "train.json", json.dumps({"n_envs": 1, "algo": "dagger"}))
        save_model_atomic(model, folder / "checkpoints" / "last.zip", {"iteration": 0, "num_timesteps": 0})
    say(f"DAgger: {settings.iterations} rounds of {settings.episodes} episodes labelled by the {cfg.oracle.noise} oracle "
        f"({len(oracle.grid)} candidates, objective {cfg.oracle.objective}) in {folder}")
    try:
        dagger(folder, env, model, oracle, settings, cfg.seed, show)
    except KeyboardInterrupt:
        raise Interrupted(f"DAgger stopped: continue it with asnmpc train --resume {folder}") from None
    return folder


def _continue_hint(folder: Path) -> str:
    """How to go on with the training in ``folder`` from its last checkpoint."""
    state = folder / "checkpoints" / "state.json"
    if not state.is_file():
        return f"it stopped before its first checkpoint: {folder} can be deleted and the training started again"
    steps = read_json(state, "num_timesteps")["num_timesteps"]
    return f"continue it from its checkpoint at step {steps} with asnmpc train --resume {folder}"
