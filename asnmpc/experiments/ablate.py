"""``asnmpc ablate``: the paper's study, optionally after the static grid that finds the best fixed
(kappa, n_u), in one resumable folder (the grid in its ``grid/`` sub-folder)."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import pandas as pd

from asnmpc.analysis import plots
from asnmpc.analysis.pareto import pareto_table
from asnmpc.analysis.report import write_report
from asnmpc.atomic import write_text_atomic
from asnmpc.errors import UserError, check_choice
from asnmpc.experiments.ceiling import run_ceiling
from asnmpc.experiments.evaluate import evaluate, open_study, plan
from asnmpc.experiments.jobs import parse_static, validate
from asnmpc.experiments.static_grid import best_static, grid_controllers, grid_table

STUDIES = ("paper", "static-grid", "ceiling")


@dataclass(frozen=True)
class AblationSpec:
    """What an ablation runs: its ``study``, the controllers, seeds per job, seeds per grid pair, ``quick``."""

    study: str
    controllers: tuple[str, ...]
    seeds: int
    grid_seeds: int
    quick: bool

    def __post_init__(self) -> None:
        check_choice("--study", self.study, STUDIES)
        if self.grid_seeds < 1:
            raise UserError(f"--grid-seeds: expected at least 1, got {self.grid_seeds}")

    @property
    def tracks(self) -> list[str]:
        return ["monteblanco", "modena"] if self.quick else ["monteblanco", "modena", "lvms"]

    @property
    def scenarios(self) -> list[str]:
        return ["nominal", "accurate"] if self.quick else ["nominal", "accurate", "inaccurate"]

    @property
    def monteblanco_only(self) -> list[str]:
        """Scenarios run on the training track only."""
        return ["feasibility"] if self.quick else ["feasibility", "inaccurate-low", "inaccurate-high"]

    def jobs(self, controllers: list[str]):
        n = 1 if self.quick else self.seeds
        return plan(controllers, self.scenarios, self.tracks, n, None) + plan(controllers, self.monteblanco_only, ["monteblanco"], n, None)

    def grid_jobs(self):
        return plan(grid_controllers(self.quick), ["accurate"], ["monteblanco"], 1 if self.quick else self.grid_seeds, None)


def run_ablation(spec: AblationSpec, base: list[str], resume: Path | None, executor: str, workers: int | None, address: str | None,
                 on_grid=None) -> tuple[Path, pd.DataFrame, pd.DataFrame, Path]:
    """Validate, open (or resume) the folder, run the grid if asked, then the study; tables, plots, report.
    ``on_grid(name, folder)`` is told the tuned pair. Returns (folder, runs, summary, report path)."""
    doc = {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(spec).items()}
    study = {**doc, "seeds": spec.seeds, "executor": executor}
    if spec.study == "ceiling":  # its own controllers, scenarios and table (experiments/ceiling.py)
        return run_ceiling({**study, "controllers": []}, base, spec.seeds, spec.quick, resume, executor, workers, address)
    resumed = open_study("ablate", base, study, "tracks", resume) if resume is not None else None  # checks only
    jobs = validate(spec.jobs(list(spec.controllers)), base)
    grid = validate(spec.grid_jobs(), base) if spec.study == "static-grid" else []
    folder = resumed or open_study("ablate", base, study, "tracks", None)
    tuned: dict[str, tuple[float, int]] = {}
    if grid:
        grid_runs, _ = evaluate(grid, base, folder / "grid", executor, workers, address)
        table = grid_table(grid_runs)
        write_text_atomic(folder / "grid" / "grid.csv", table.to_csv(index=False))
        plots.static_grid(table, folder / "grid" / "plots" / "grid_map.png")
        name = best_static(table)
        tuned[name] = parse_static(name)
        if on_grid is not None:
            on_grid(name, folder / "grid")
        jobs += validate(spec.jobs([name]), base)
    runs, summary = evaluate(jobs, base, folder, executor, workers, address)
    front = None
    if grid:
        front = pareto_table(grid_runs, runs[(runs.scenario == "accurate") & (runs.track == "monteblanco")])
        write_text_atomic(folder / "pareto.csv", front.to_csv(index=False))
        plots.pareto(front, folder / "plots" / "pareto.png")
    return folder, runs, summary, write_report(folder, runs, summary, tuned, front)
