"""A training's records that are read without torch: the layout of SB3's monitor CSV, ``eval.csv`` (one row per
evaluation), the stopping rule over its scores, and the names of a DAgger run's records."""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from asnmpc.atomic import write_text_atomic

MONITOR_HEADER_LINES = 2  # SB3's monitor CSV: a JSON comment line and the column names, then one row per episode

# A DAgger run's records (``train --algo dagger``, rl/imitation.py), relative to its run folder.
DATASET = "dataset.parquet"  # one row per labelled interval: round, episode, step, observation, the oracle's action, scores
FITS = "dagger.csv"  # one row per fit
PROGRESS = "checkpoints/dagger.json"  # the episodes of the current round recorded so far


# The agents issue's stopping rule: train until no evaluation of the last 25 % of the steps beat the best, and
# to at least 100,000 steps.
PLATEAU_WINDOW = 0.25
PLATEAU_MIN_STEPS = 100_000


@dataclass(frozen=True)
class Plateau:
    """Where a training stands by the stopping rule: its steps, the best evaluation (the first lowest score) and
    the fewest steps at which the rule holds if no later evaluation beats that best."""

    steps: int
    best_step: int
    best_score: float
    steps_needed: int

    @property
    def plateaued(self) -> bool:
        return self.steps >= self.steps_needed


def plateau(evals: pd.DataFrame, steps: int | None = None, min_steps: int = PLATEAU_MIN_STEPS, window: float = PLATEAU_WINDOW) -> Plateau:
    """The stopping rule on ``eval.csv``'s rows (``num_timesteps``, ``score``) of a training of ``steps`` steps
    (default: its last evaluation's): plateaued once the steps reach ``min_steps`` and the best evaluation lies
    before the last ``window`` (a fraction) of them."""
    rows = evals.dropna(subset=["score"]).sort_values("num_timesteps", kind="stable").reset_index(drop=True)
    best = int(rows.score.idxmin())
    best_step = int(rows.num_timesteps[best])
    needed = max(int(min_steps), math.ceil(best_step / (1.0 - window) - 1e-9))
    last = int(rows.num_timesteps.max())
    return Plateau(last if steps is None else max(int(steps), last), best_step, float(rows.score[best]), needed)


EVAL_COLUMNS = ["num_timesteps", "eval_return", "mean_max_abs_e_lat_m", "early_stops", "violated_intervals", "infeasible_intervals", "score"]


def append_eval_row(path: Path, row: list) -> None:
    """Append ``row`` to ``eval.csv`` under ``EVAL_COLUMNS``; a file of an older asnmpc, without the interval
    counts, is first rewritten (atomically) with those columns empty in its rows."""
    new = not path.is_file()
    if not new:
        with open(path, newline="") as f:
            header = next(csv.reader(f), [])
        if header != EVAL_COLUMNS:
            write_text_atomic(path, pd.read_csv(path).reindex(columns=EVAL_COLUMNS).to_csv(index=False, lineterminator="\r\n"))  # csv.writer's endings
    with open(path, "a", newline="") as f:
        w = csv.writer(f)
        if new:
            w.writerow(EVAL_COLUMNS)
        w.writerow(row)


def steps_per_hour(progress_files: list[Path]) -> float | None:
    """A training's mean environment steps per hour from SB3's ``progress*.csv`` logs (one row per rollout):
    the steps over the wall time between each start's first and last rollout (a start: a file, or a row whose
    ``time/time_elapsed`` falls), so each start's set-up is left out and its evaluations and checkpoints are in.
    None when no start logged two rollouts."""
    steps = seconds = 0.0
    for path in progress_files:
        rows = pd.read_csv(path, usecols=["time/total_timesteps", "time/time_elapsed"]).dropna()
        start = (rows["time/time_elapsed"].diff() < 0).cumsum()
        for _, seg in rows.groupby(start):
            steps += float(seg["time/total_timesteps"].iloc[-1] - seg["time/total_timesteps"].iloc[0])
            seconds += float(seg["time/time_elapsed"].iloc[-1] - seg["time/time_elapsed"].iloc[0])
    return steps / seconds * 3600.0 if seconds > 0 else None
