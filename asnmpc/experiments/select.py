"""``asnmpc agents select``: a training's kept policies (``ppo.keep_evaluated``) judged on more seeds than the
few episodes that picked its ``best.zip``, each paired by seed against a reference controller (the shipped both
agent by default, or any other, e.g. the best static pair).

Every candidate runs as the adaptive SNMPC with its own policy file (``Job.label`` ``step-<n>``) beside the
reference on the same seeds, scenarios and track. The candidates are ranked by their mean return difference
over the scenarios (the paper's reward, Eq. 6, which weighs tracking, violations and infeasible calls), the
score a selection by ``ppo.eval_score=return`` uses; each scenario's paired verdict comes with it.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from asnmpc.atomic import write_atomic
from asnmpc.errors import UserError
from asnmpc.experiments.config import load_config
from asnmpc.experiments.evaluate import execute, open_study, seed_range, write_tables
from asnmpc.experiments.jobs import Job, validate
from asnmpc.rl.selection import EVALUATED_DIR, kept_policies

CANDIDATE = "step-"  # a candidate's label: this and its step
AGENT_CONTROLLER = "asnmpc"  # the controller every candidate runs as, with its own policy file
REFERENCE_CONTROLLER = AGENT_CONTROLLER  # the default reference: the shipped both agent


def candidates(run: Path, from_step: int = 0) -> dict[int, Path]:
    """The kept policies of ``run`` from ``from_step`` on, by step."""
    kept = {step: p for step, p in kept_policies(run).items() if step >= from_step}
    if not kept:
        raise UserError(f"{run}: no kept policies from step {from_step} on in {EVALUATED_DIR}/ "
                        "(expected a training run with ppo.keep_evaluated=true)")
    return kept


def selection_jobs(kept: dict[int, Path], scenarios: list[str], track: str, seeds: list[int], reference: str = REFERENCE_CONTROLLER) -> list[Job]:
    """The reference's jobs, then each candidate's (the adaptive SNMPC with its policy) on the same scenarios and seeds."""
    jobs = [Job(reference, sc, track, s) for sc in scenarios for s in seeds]
    return jobs + [Job(AGENT_CONTROLLER, sc, track, s, str(path), f"{CANDIDATE}{n}") for n, path in kept.items() for sc in scenarios for s in seeds]


def rank(summary: pd.DataFrame, reference: str = REFERENCE_CONTROLLER) -> pd.DataFrame:
    """One row per candidate, best first: its step, the mean return difference over the scenarios, and per
    scenario its return difference, gain in max |e_lat| (%), violations difference and verdict."""
    rows = []
    for name, g in summary[summary.controller != reference].groupby("controller"):
        row: dict = {"step": int(str(name).removeprefix(CANDIDATE)), "mean_return_diff": float(g.return_diff.mean())}
        for r in g.itertuples():
            row.update({f"{r.scenario}_return_diff": r.return_diff, f"{r.scenario}_gain_pct": r.improvement_max_e_lat_pct,
                        f"{r.scenario}_violations_diff": r.violations_diff, f"{r.scenario}_verdict": r.verdict})
        rows.append(row)
    return pd.DataFrame(rows).sort_values(["mean_return_diff", "step"], ascending=[False, True]).reset_index(drop=True)


def select(run: Path, scenarios: list[str], seeds: int, first_seed: int, from_step: int, track: str | None, base: list[str],
           executor: str, workers: int | None, address: str | None, resume: Path | None, show: bool = True,
           reference: str = REFERENCE_CONTROLLER) -> tuple[Path, pd.DataFrame, pd.DataFrame]:
    """Judge the kept policies of ``run`` in a new ``runs/select/`` folder (or finish ``resume``): its
    ``runs.csv``, ``summary.csv`` (paired against ``reference``, a controller name of ``eval``) and ``select.csv``
    (``rank``, with each candidate's policy file)."""
    seed_list = seed_range(seeds, first_seed)
    kept = candidates(run, from_step)
    track = track or load_config(Path(run) / "config.yaml")[0].track.name
    jobs = validate(selection_jobs(kept, scenarios, track, seed_list, reference), base)
    spec = {"run": str(run), "candidates": {str(n): str(p) for n, p in kept.items()}, "scenarios": list(scenarios), "track": track,
            "seeds": seed_list, "reference": reference, "executor": executor}
    folder = open_study("select", base, spec, Path(run).name, resume)
    execute(jobs, base, folder, executor, workers, address, show)
    _, summary = write_tables(folder, reference)
    ranked = rank(summary, reference).assign(policy=lambda t: [str(kept[n]) for n in t.step])
    write_atomic(folder / "select.csv", lambda p: ranked.to_csv(p, index=False))
    return folder, summary, ranked
