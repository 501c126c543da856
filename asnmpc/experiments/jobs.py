"""Evaluation jobs: one controller x scenario x track x seed, each in its own folder.

For one seed every controller faces the same noise realisation and sigma schedule (the noise is
seeded by the job's seed), so comparisons are paired. The static and the adaptive SNMPC run through
the same environment as training; the NMPC runs the plain closed loop.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from asnmpc.analysis.tables import ORACLE_COLUMNS
from asnmpc.atomic import write_atomic, write_text_atomic
from asnmpc.errors import UserError
from asnmpc.experiments.agents import shipped_policy
from asnmpc.experiments.build import build_controller, build_loop, build_track, noise_free
from asnmpc.experiments.config import AppConfig, check_effective, compose_config, override_keys, to_yaml
from asnmpc.experiments.controllers import CONTROLLERS, ORACLE, ORACLE_PATTERN, SCHEDULED_PATTERN, STATIC_PATTERN
from asnmpc.experiments.env_factory import build_env, evaluation_config
from asnmpc.experiments.scenarios import scenario_overrides
from asnmpc.paths import group_options
from asnmpc.rl.oracle import NOISES, OBJECTIVES, Oracle
from asnmpc.rl.policy import LAYOUT, load_policy, read_layout
from asnmpc.rl.spaces import ESTIMATE_FIELDS


@dataclass(frozen=True)
class Job:
    controller: str
    scenario: str
    track: str
    seed: int
    policy: str | None = None  # a policy file for an adaptive controller
    label: str | None = None  # the name in the folder and tables instead of the controller's (candidate policies of one controller)

    @property
    def name(self) -> str:
        return self.label or self.controller

    @property
    def key(self) -> str:
        return f"{self.name}__{self.scenario}__{Path(self.track).stem}__s{self.seed}"

    @property
    def group(self) -> tuple[str, str, str, str | None]:
        """The job without its seed: the runs a summary row aggregates."""
        return (self.controller, self.scenario, self.track, self.policy)


def static_name(kappa: float, n_u: int) -> str:
    """A static SNMPC with its own kappa and n_u, e.g. ``ssnmpc-k0.2-n10``."""
    return f"ssnmpc-k{kappa:g}-n{n_u}"


def parse_static(name: str) -> tuple[float, int] | None:
    """(kappa, n_u) of a parametric ``STATIC_PATTERN`` name, else None."""
    parts = name.split("-")
    if len(parts) == 3 and parts[0] == "ssnmpc" and parts[1][:1] == "k" and parts[2][:1] == "n":
        try:
            return float(parts[1][1:]), int(parts[2][1:])
        except ValueError:
            return None
    return None


def parse_oracle(name: str) -> tuple[str, str] | None:
    """(noise, objective) of an ``ORACLE_PATTERN`` name, else None."""
    prefix = f"{ORACLE}-"
    if not name.startswith(prefix):
        return None
    noise, _, objective = name[len(prefix):].partition("-")
    return (noise, objective) if noise in NOISES and objective in OBJECTIVES else None


def is_oracle(name: str) -> bool:
    """Whether ``name`` is the oracle, with or without its noise and objective."""
    return name == ORACLE or parse_oracle(name) is not None


def kappa_schedules() -> list[str]:
    """The hand placements of kappa (``conf/kappa_schedule/*.yaml``) but ``none``."""
    return [name for name in group_options("kappa_schedule") if name != "none"]


def split_scheduled(name: str) -> tuple[str, str | None, float | None]:
    """(controller, kappa schedule, its kappa or None) of a ``SCHEDULED_PATTERN`` name; (name, None, None) otherwise."""
    base, sep, placed = name.partition("+")
    if not sep:
        return name, None, None
    schedule, at, kappa = placed.partition("@")
    if schedule not in kappa_schedules() or base == "nmpc":
        known = ", ".join(kappa_schedules())
        raise UserError(f"controller '{name}': expected an SNMPC controller+kappa schedule ({known}), optionally @kappa")
    try:
        return base, schedule, float(kappa) if at else None
    except ValueError:
        raise UserError(f"controller '{name}': expected a number after @, got '{kappa}'") from None


def controller_overrides(name: str) -> list[str]:
    """Config overrides of a controller name, including the parametric ``STATIC_PATTERN`` and ``SCHEDULED_PATTERN``."""
    base, schedule, kappa = split_scheduled(name)
    if schedule is not None:
        return [*controller_overrides(base), f"kappa_schedule={schedule}", *([f"rl.kappa_schedule.kappa={kappa}"] if kappa is not None else [])]
    if name in CONTROLLERS:
        return list(CONTROLLERS[name][0])
    static = parse_static(name)
    if static is not None:
        kappa, n_u = static
        return ["controller=snmpc", "adapt=none", f"controller.mpc.kappa={kappa}", f"controller.mpc.n_u={n_u}"]
    oracle = parse_oracle(name)
    if oracle is not None:
        return [*CONTROLLERS[ORACLE][0], f"oracle.noise={oracle[0]}", f"oracle.objective={oracle[1]}"]
    raise UserError(f"unknown controller '{name}' (known: {', '.join(CONTROLLERS)}, {STATIC_PATTERN}, {ORACLE_PATTERN}, or {SCHEDULED_PATTERN})")


def policy_for(job: Job) -> Path | None:
    controller_overrides(job.controller)
    if job.policy is not None:
        return Path(job.policy)
    agent = CONTROLLERS.get(split_scheduled(job.controller)[0], ([], None))[1]
    return shipped_policy(agent) if agent else None


def job_config(job: Job, base: list[str]):
    """The composed config of a job: base overrides, the controller's, the scenario's, track and seed.
    The jobs of a group share one composition (``compose_config``), each with its own seed."""
    policy = policy_for(job)
    ov = [*controller_overrides(job.controller), *scenario_overrides(job.scenario), f"track.name={job.track}", *base]
    if policy is not None:
        layout_file = policy.parent / LAYOUT
        if not policy.is_file():
            raise UserError(f"policy file {policy}: not found" + (" (no shipped agent yet: train one or pass --policy)" if job.policy is None else ""))
        if not layout_file.is_file():
            raise UserError(f"policy {policy}: no {LAYOUT} beside it")
        layout = read_layout(layout_file)
        ov.append(f"adapt={layout['action']['mode']}")
        # The static values the agent was trained around, in force (and observed) until its first action; a base
        # override of one stays, and the layout check refuses it where it differs.
        given = override_keys(base)
        ov += [f"controller.mpc.{key}={layout['action'][key]}" for key in ("kappa", "n_u")
               if key in layout["action"] and f"controller.mpc.{key}" not in given]
        if {f["name"] for f in layout["observation"]} >= {name for name, _ in ESTIMATE_FIELDS}:  # an agent that observes the estimate
            ov += ["estimator=innovation", "rl.observe_estimate=true"]
        if layout["action"].get("choose_estimate"):  # an agent that chooses between the assumption and the estimate
            ov.append("rl.choose_estimate=true")
    cfg, node = compose_config(ov)
    cfg.seed = node.seed = job.seed
    check_effective(cfg, base, job.controller)
    return (cfg, node), policy


def validate(jobs: list[Job], base: list[str]) -> list[Job]:
    """Compose every distinct job config and check policy layouts, before anything runs. Returns the jobs
    to run: without noise the seed changes nothing (the noise is all it seeds), so such a job runs its
    group's lowest seed only, and the tables pair that one run with every seed of a noisy scenario."""
    quiet: dict[tuple, bool] = {}
    lowest: dict[tuple, int] = {}
    for job in jobs:
        lowest[job.group] = min(lowest.get(job.group, job.seed), job.seed)
        if job.group in quiet:
            continue
        (cfg, _), policy = job_config(job, base)
        build_track(cfg)
        if is_oracle(job.controller):
            check_oracle(cfg)
        if policy is not None:
            load_policy(policy, build_env(evaluation_config(cfg)).layout())
        quiet[job.group] = noise_free(cfg)
    return [j for j in jobs if not quiet[j.group] or j.seed == lowest[j.group]]


def check_oracle(cfg: AppConfig) -> None:
    """A ``UserError`` for an oracle's job that cannot run: its grid or settings, or an MPC without PCE samples."""
    if cfg.controller.name != "snmpc" or cfg.controller.mpc.n_samples < 1:
        raise UserError(f"{ORACLE}: expected the SNMPC with PCE samples (controller=snmpc, controller.mpc.n_samples >= 1), "
                        f"got controller={cfg.controller.name} with {cfg.controller.mpc.n_samples} samples")
    cfg.oracle.check(cfg.controller.mpc.N)




def run_job(job: Job, base: list[str], folder: Path) -> dict:
    """Run one job into ``folder`` (summary.json is written last: its presence marks a finished job). The oracle's
    job also writes ``oracle.csv``: every candidate's score at every interval, and which was chosen."""
    (cfg, node), policy = job_config(job, base)
    oracle_rows: list[list] = []
    if job.controller == "nmpc":
        controller = build_controller(cfg)
        loop = build_loop(cfg, controller)
        result = loop.run()
    else:
        cfg = evaluation_config(cfg)
        env = build_env(cfg)
        if is_oracle(job.controller):  # checked by ``validate`` before any job runs
            oracle = Oracle(env, cfg.oracle, cfg.seed)

            def act(_obs):
                action, scores = oracle.choose()
                s_m = float(env.loop.ref.s[0]) % env.track.length  # where the interval starts
                interval = len(oracle_rows) // len(scores)
                for kappa, n_u, score in scores:
                    picked = bool((oracle.action(kappa, n_u) == action).all())
                    oracle_rows.append([interval, env.loop.k * cfg.sim.dt, s_m, kappa, n_u, score, picked])
                return action
        else:
            model = load_policy(policy, env.layout()) if policy is not None else None

            def act(obs):
                return model.predict(obs, deterministic=True)[0] if model is not None else 0  # adapt=none: one action
        obs, _ = env.reset(seed=cfg.seed, options={"noise_seed": cfg.seed, "start_s": cfg.sim.start_s})
        done, episode_return, chosen = False, 0.0, []
        while not done:
            obs, reward, term, trunc, info = env.step(act(obs))
            episode_return += reward
            chosen.append(info["estimate_chosen"])
            done = term or trunc
        result = env.loop.result()
        result.summary["episode_return"] = episode_return
        if env.codec.choose_estimate:
            result.summary["estimate_share"] = float(np.mean(chosen))  # of the agent's intervals
    folder.mkdir(parents=True, exist_ok=True)
    if oracle_rows:
        write_atomic(folder / "oracle.csv", lambda p: pd.DataFrame(oracle_rows, columns=ORACLE_COLUMNS).to_csv(p, index=False))
    write_text_atomic(folder / "config.yaml", to_yaml(node))
    write_atomic(folder / "log.parquet", lambda p: result.log.to_parquet(p, index=False))
    summary = {"controller": job.name, "scenario": job.scenario, "track": Path(job.track).stem, "seed": job.seed, **result.summary}
    if "kappa" in result.log:
        summary["kappa_mean"] = float(np.nanmean(result.log["kappa"]))
        summary["n_u_mean"] = float(np.nanmean(result.log["n_u"]))
    write_text_atomic(folder / "summary.json", json.dumps(summary, indent=2))
    return summary
