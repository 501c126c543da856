"""The static front of any folder of ``eval``, ``ablate`` or ``agents select``: per scenario and track, the static
SNMPCs ``ssnmpc-k<kappa>-n<n_u>`` among its controllers are the grid, and every other controller is placed against
its front (``analysis.pareto``), by the means and by the paired verdicts."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from asnmpc.analysis.pareto import pareto_table
from asnmpc.analysis.tables import collect_runs, finished_jobs
from asnmpc.atomic import write_atomic
from asnmpc.errors import UserError
from asnmpc.experiments.jobs import parse_static


def front_table(runs: pd.DataFrame) -> pd.DataFrame:
    """``pareto_table`` per scenario and track of ``runs`` that has at least one static SNMPC, each row labelled with its scenario and track."""
    tables = []
    for (sc, tr), g in runs.groupby(["scenario", "track"], sort=True):
        static = g.controller.map(parse_static).notna()
        if static.any():
            tables.append(pareto_table(g[static], g[~static]).assign(scenario=sc, track=tr))
    if not tables:
        raise UserError("no static SNMPC among the folder's controllers (expected some ssnmpc-k<kappa>-n<n_u> to form the grid)")
    t = pd.concat(tables, ignore_index=True)
    return t[["scenario", "track", *[c for c in t.columns if c not in ("scenario", "track")]]]


def write(folder: Path) -> tuple[pd.DataFrame, list[Path]]:
    """``front.csv`` (``front_table``) and one figure per scenario and track (``plots/front_<scenario>_<track>.png``)
    in ``folder``, each atomically; bad input raises before anything is written."""
    from asnmpc.analysis import plots

    folder = Path(folder)
    finished_jobs(folder)  # one error line when there are none
    table = front_table(collect_runs(folder / "jobs"))
    write_atomic(folder / "front.csv", lambda p: table.to_csv(p, index=False))
    figures = [plots.pareto(t, folder / "plots" / f"front_{sc}_{tr}.png", title=f"{sc}, {tr}")
               for (sc, tr), t in table.groupby(["scenario", "track"], sort=True)]
    return table, figures
