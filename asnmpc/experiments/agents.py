"""Shipping a trained agent: a training run folder's selected policy, its resumable checkpoint and its
record, copied into ``asnmpc/agents/<name>/``, where ``eval`` finds it and ``train --resume`` goes on."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pandas as pd
from omegaconf import OmegaConf

from asnmpc.atomic import write_text_atomic
from asnmpc.errors import UserError, read_json
from asnmpc.rl.policy import LAYOUT, load_model
from asnmpc.rl.records import (DATASET, FITS, MONITOR_HEADER_LINES, PLATEAU_MIN_STEPS, PLATEAU_WINDOW, PROGRESS, Plateau, plateau,
                                steps_per_hour)
from asnmpc.rl.selection import EVALUATED_DIR, kept_policies

AGENTS_DIR = Path(__file__).resolve().parent.parent / "agents"
# What a shipped agent holds besides policy.zip (the run's best.zip, else its final policy), each if present: a PPO
# run's evaluations and episodes, a DAgger run's data set, fits and position, so the agent resumes as its run would.
AGENT_MARK = "agent.json"  # in a shipped agent's folder: which of the run's policies its policy.zip is
RECORD = ("config.yaml", "overrides.yaml", "meta.json", "train.json", LAYOUT, "eval.csv", "eval.json", "monitor.monitor.csv",
          "learning_curve.png", "checkpoints/last.zip", "checkpoints/state.json", DATASET, FITS, PROGRESS)


def shipped_policy(name: str) -> Path:
    """The policy file of the shipped agent ``name`` (``asnmpc/agents/<name>/policy.zip``)."""
    return AGENTS_DIR / name / "policy.zip"


def policy_files(folder: Path) -> tuple[str, str]:
    """(best, final) policy file names of a training folder: ``best.zip`` and ``policy.zip`` in a run folder and
    in an agent shipped with its final policy; ``policy.zip`` (what ``eval`` loads) and ``final.zip`` in an agent
    shipped with its best; ``best.zip`` and ``final.zip`` in an agent shipped with a kept policy, which stays."""
    mark = Path(folder) / AGENT_MARK
    shipped = json.loads(mark.read_text()).get("policy") if mark.is_file() else "policy.zip"
    if shipped == "policy.zip":
        return "best.zip", "policy.zip"
    return ("policy.zip", "final.zip") if shipped == "best.zip" else ("best.zip", "final.zip")


def ship(run: Path, name: str, agents_dir: Path = AGENTS_DIR, final: bool = False, step: int | None = None) -> Path:
    """Copy the training run ``run`` into ``agents_dir/name`` (replacing what was there); returns the folder.

    ``policy.zip`` is the run's ``best.zip`` (the multi-seed evaluation's choice) when it has one, or with
    ``final`` the run's final policy (its ``policy.zip``: where the selection's score is not the criterion the
    agent is judged by), or with ``step`` its kept policy ``evaluated/<step>.zip`` (as ``agents select`` ranks
    them). The checkpoint and ``config.yaml`` make the folder a training run itself: ``train --resume`` continues
    it, keeping ``policy.zip`` the best evaluation's policy and writing the final one as ``final.zip``, or, shipped
    ``final``, writing the final one as ``policy.zip`` and a better evaluation's as ``best.zip``, or, shipped a
    kept policy, keeping it and writing the others as ``final.zip`` and ``best.zip`` (``policy_files``).
    """
    run = Path(run)
    for need in ("config.yaml", "train.json", LAYOUT, "checkpoints/last.zip"):
        if not (run / need).is_file():
            raise UserError(f"{run}: not a training run folder to ship (no {need})")
    if not name or not name.replace("_", "").replace("-", "").isalnum():
        raise UserError(f"agent name '{name}': use letters, digits, '-' and '_' only")
    if final and step is not None:
        raise UserError("agents ship: --final and --step name different policies; give one of them")
    if step is not None:
        kept = kept_policies(run)
        if step not in kept:
            raise UserError(f"{run}: no kept policy {EVALUATED_DIR}/{step}.zip to ship (kept steps: {list(kept) or 'none'})")
        policy = kept[step]
    else:
        policy = run / "best.zip" if (run / "best.zip").is_file() and not final else run / "policy.zip"
        if not policy.is_file():
            raise UserError(f"{run}: no {'final policy.zip' if final else 'best.zip or policy.zip'} to ship")
    for what, path in (("policy", policy), ("checkpoint", run / "checkpoints" / "last.zip")):
        load_model(path, what)  # a damaged file is not shipped
    dest = Path(agents_dir) / name
    tmp = dest.parent / f".{name}.partial"
    shutil.rmtree(tmp, ignore_errors=True)
    (tmp / "checkpoints").mkdir(parents=True)
    shutil.copy2(policy, tmp / "policy.zip")
    for rel in RECORD:
        if (run / rel).is_file():
            shutil.copy2(run / rel, tmp / rel)
    for old in (run / "logs").glob("progress*.csv"):
        shutil.copy2(old, tmp / old.name)
    write_text_atomic(tmp / AGENT_MARK, json.dumps({"shipped_from": str(run), "policy": policy.relative_to(run).as_posix()}))
    if (dest / "README.md").is_file():
        shutil.copy2(dest / "README.md", tmp / "README.md")
    shutil.rmtree(dest, ignore_errors=True)
    tmp.rename(dest)
    return dest


def run_setting(folder: Path, key: str, default=None):
    """The value of ``key`` (dotted, e.g. ``ppo.total_steps``) in the run folder's config.yaml; ``default`` where the
    folder has no config or the config has no such key."""
    config = Path(folder) / "config.yaml"
    return OmegaConf.select(OmegaConf.load(config), key, default=default) if config.is_file() else default


def selected_by_return(folder: Path) -> bool:
    """Whether ``folder``'s evaluations score minus the mean episode return (``ppo.eval_score=return`` in its
    config.yaml), not max |e_lat| in metres (the default, and every folder from before the option)."""
    return run_setting(folder, "ppo.eval_score", "e_lat") == "return"


def score_text(score: float, by_return: bool) -> str:
    """An evaluation's score as a user reads it: the mean return, or the score in metres."""
    return f"mean return {-score:.3f}" if by_return else f"score {score:.3f} m"


def dagger_status(folder: Path) -> dict | None:
    """Where a DAgger run (``train --algo dagger``) stands: its rounds, labels and last fit; None for another run."""
    folder = Path(folder)
    if not (folder / FITS).is_file() and not (folder / PROGRESS).is_file():
        return None
    rounds, episodes = run_setting(folder, "algo.iterations"), run_setting(folder, "algo.episodes")
    at = read_json(folder / PROGRESS, "iteration") if (folder / PROGRESS).is_file() else {}
    fits = pd.read_csv(folder / FITS) if (folder / FITS).is_file() else pd.DataFrame()
    record = {"algorithm": "dagger", "rounds fitted": f"{len(fits)} of {rounds}",
              "episodes of the current round": f"{at.get('episode', 0)} of {episodes}" if len(fits) < (rounds or 0) else "done",
              "labels": int(fits.labels.iloc[-1]) if len(fits) else 0}
    if len(fits):
        last = fits.iloc[-1]
        record |= {"last fit: loss (nats per label)": f"{last.loss_nats:.3f}",
                   "last fit: labels the policy reproduces": f"{last.agreement:.1%}"}
    return record


def check_window(window: float) -> None:
    """Refuse a stopping-rule window that is not a fraction of the steps in [0, 1)."""
    if not 0.0 <= window < 1.0:
        raise UserError(f"--window: expected a fraction of the steps in [0, 1), got {window}")


def training_status(folder: Path, min_steps: int = PLATEAU_MIN_STEPS, window: float = PLATEAU_WINDOW) -> tuple[Plateau, dict]:
    """Where the training in ``folder`` (a run folder or a shipped agent) stands: the stopping rule on its
    ``eval.csv`` over the steps of its checkpoint (or of its last evaluation), and a record of the checkpoint,
    the evaluations and the training episodes."""
    folder = Path(folder)
    check_window(window)
    path = folder / "eval.csv"
    if not path.is_file():
        raise UserError(f"{folder}: no eval.csv (expected a training run folder or a shipped agent with evaluations)")
    evals = pd.read_csv(path)
    if "score" not in evals or evals.score.isna().all():
        raise UserError(f"{path}: no scored evaluation in it (expected the columns num_timesteps and score)")
    state = folder / "checkpoints" / "state.json"
    checkpoint = int(read_json(state, "num_timesteps")["num_timesteps"]) if state.is_file() else None
    p = plateau(evals, checkpoint, min_steps, window)
    best = evals[evals.num_timesteps == p.best_step].iloc[0]
    by_return = selected_by_return(folder)
    record = {
        "checkpoint step": "none" if checkpoint is None else checkpoint,
        "evaluations": int(evals.score.notna().sum()),
        "last evaluation step": int(evals.num_timesteps.max()),
        "first evaluation": score_text(float(evals.score.dropna().iloc[0]), by_return),
        "best evaluation": score_text(p.best_score, by_return),
        "best step": p.best_step,
        "best mean max abs e_lat (m)": float(best.mean_max_abs_e_lat_m),
        "best early stops": int(best.early_stops),
    }
    rate = steps_per_hour(sorted(folder.glob("progress*.csv")) + sorted((folder / "logs").glob("progress*.csv")))
    record["mean steps/h"] = "unknown" if rate is None else round(rate)
    monitor = folder / "monitor.monitor.csv"
    if monitor.is_file():
        episodes = pd.read_csv(monitor, skiprows=MONITOR_HEADER_LINES - 1)
        last = episodes.tail(max(len(episodes) // 4, 1))
        record["training episodes"] = len(episodes)
        record["median episode length, last quarter (steps)"] = float(last.l.median()) if len(last) else float("nan")
    return p, record


def plateau_verdict(folder: Path, p: Plateau, window: float = PLATEAU_WINDOW) -> str:
    """One line: whether the training has plateaued by the rule, and if not how to go on to where it can."""
    where = f"the best evaluation ({score_text(p.best_score, selected_by_return(folder))}) is at step {p.best_step:,} of {p.steps:,}"
    if p.plateaued:
        return f"plateaued: {where}, and none of the last {window:.0%} of the steps beat it"
    target = run_setting(folder, "ppo.total_steps")
    if target is not None and target >= p.steps_needed:  # its own target already reaches where the rule can hold
        return f"not plateaued: {where}; go on to its target of {target:,} steps with asnmpc train --resume {folder}"
    return f"not plateaued: {where}; go on with asnmpc train --resume {folder} --steps {p.steps_needed}"
