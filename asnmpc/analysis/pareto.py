"""Tracking and constraints together: each controller as a point (mean max |e_lat| in m, true-h violations
per run) with 95 % intervals, the front of the static grid, and where each other controller lies from it.

Both axes are minimised. A point dominates another when it is no worse on both and better on one. The
static front is the grid's non-dominated set; a controller that no grid point dominates and that
dominates some point of the front lies below the front (better), one that neither dominates nor is dominated
lies on it, and one that some grid point dominates lies above it (worse).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from asnmpc.analysis.tables import mean_ci

X, Y = "constraint_violations", "max_abs_e_lat_m"


def points(runs: pd.DataFrame, kind: str) -> pd.DataFrame:
    """One row per controller of ``runs``: means and CI half-widths of both axes, ``kind`` as given."""
    rows = []
    for c, g in runs.groupby("controller", sort=True):
        (x, x_ci), (y, y_ci) = mean_ci(g[X].to_numpy(float)), mean_ci(g[Y].to_numpy(float))
        rows.append({"controller": c, "kind": kind, "seeds": len(g), X: x, f"{X}_ci95": x_ci, Y: y, f"{Y}_ci95": y_ci})
    return pd.DataFrame(rows)


def _dominates(a: np.ndarray, b: np.ndarray) -> bool:
    return bool(np.all(a <= b) and np.any(a < b))


def front(pts: pd.DataFrame) -> pd.DataFrame:
    """The non-dominated rows of ``pts``, sorted by violations."""
    v = pts[[X, Y]].to_numpy()
    keep = [not any(_dominates(v[j], v[i]) for j in range(len(v)) if j != i) for i in range(len(v))]
    return pts[keep].sort_values(X)


def position(point: pd.Series, grid: pd.DataFrame) -> str:
    """``below``, ``on`` or ``above`` the static front of ``grid`` (see the module docstring)."""
    p, v = point[[X, Y]].to_numpy(float), front(grid)[[X, Y]].to_numpy(float)
    if any(_dominates(q, p) for q in v):
        return "above"
    return "below" if any(_dominates(p, q) for q in v) else "on"


def pareto_table(grid_runs: pd.DataFrame, other_runs: pd.DataFrame) -> pd.DataFrame:
    """The grid's points with ``on_front``, then the other controllers' with their ``position``."""
    grid = points(grid_runs, "static grid")
    on = set(front(grid).controller)
    grid["position"] = ["on" if c in on else "above" for c in grid.controller]
    others = points(other_runs, "compared")
    others["position"] = [position(r, grid) for _, r in others.iterrows()]
    return pd.concat([grid, others], ignore_index=True)
