"""``asnmpc simulate``: one closed-loop run written to its own run folder."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pandas as pd
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from asnmpc.atomic import write_atomic, write_text_atomic
from asnmpc.experiments.build import build_controller, build_loop, runs_root
from asnmpc.experiments.config import AppConfig, to_yaml
from asnmpc.experiments.rundir import collect_meta, run_folder, write_provenance
from asnmpc.sim.simulator import SimResult


def write_result(folder: Path, result: SimResult) -> None:
    """``log.parquet``, ``summary.json`` and ``sigma_schedule.csv`` (when noisy), each atomically."""
    write_atomic(folder / "log.parquet", lambda p: result.log.to_parquet(p, index=False))
    write_text_atomic(folder / "summary.json", json.dumps(result.summary, indent=2))
    if result.sigma_schedule:
        write_atomic(folder / "sigma_schedule.csv", lambda p: pd.DataFrame(result.sigma_schedule).to_csv(p, index=False))


def simulate(cfg: AppConfig, node, overrides: list[str], progress: bool = True) -> tuple[Path, dict]:
    """Build everything from the config first (so bad input writes nothing), run, write the folder."""
    controller = build_controller(cfg)
    loop = build_loop(cfg, controller)
    with run_folder(runs_root(cfg), "simulate", loop.track.name, cfg.tag or controller.name) as rf:
        write_provenance(rf.path, to_yaml(node), overrides, collect_meta({"seed": cfg.seed}, sys.argv))
        if progress:
            with Progress(TextColumn("simulate"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), transient=True) as bar:
                task = bar.add_task("steps", total=int(round(cfg.sim.duration_s / cfg.sim.dt)))
                result = loop.run(lambda k, n: bar.update(task, completed=k + 1) if k % 50 == 0 else None)
        else:
            result = loop.run()
        write_result(rf.path, result)
    return rf.final, result.summary
