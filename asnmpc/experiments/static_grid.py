"""The static grid study: the best fixed (kappa, n_u) on the training track, to compare the agent with
a tuned static SNMPC, not only the default one."""

from __future__ import annotations

import numpy as np
import pandas as pd

from asnmpc.experiments.jobs import parse_static, static_name

KAPPAS = [round(0.2 * i, 1) for i in range(11)]  # 0, 0.2, ..., 2.0
N_US = [5, 10, 15, 20, 25, 30, 35, 38]


def grid_controllers(quick: bool = False) -> list[str]:
    kappas, n_us = ([0.0, 1.0], [5, 25]) if quick else (KAPPAS, N_US)
    return [static_name(k, n) for k in kappas for n in n_us]


def grid_table(runs: pd.DataFrame) -> pd.DataFrame:
    """One row per grid point: kappa, n_u, the mean max |e_lat| (m), infeasible calls and early stops."""
    pairs = runs.controller.map(parse_static)
    g = runs.assign(kappa=pairs.str[0], n_u=pairs.str[1], early=runs.stop_reason != "duration")
    return (g.groupby(["kappa", "n_u"])
            .agg(max_abs_e_lat_m=("max_abs_e_lat_m", "mean"), infeasible_calls=("infeasible_calls", "mean"),
                 early_stops=("early", "sum"), seeds=("seed", "nunique"))
            .reset_index())


def best_static(table: pd.DataFrame) -> str:
    """The grid point of ``grid_table`` with the smallest mean max |e_lat| among those with the fewest
    early stops and infeasible calls (a tuned controller must also be feasible)."""
    g = table[table.early_stops == table.early_stops.min()]
    g = g[g.infeasible_calls <= np.nanmin(g.infeasible_calls) + 1e-9] if len(g) > 1 else g
    best = g.loc[g.max_abs_e_lat_m.idxmin()]
    return static_name(float(best.kappa), int(best.n_u))
