"""Tracking and constraints together: each controller as a point (mean max |e_lat| in m, true-h violations
per run) with 95 % intervals, the front of the static grid, and where each other controller lies from it.

Both axes are minimised. A point dominates another when it is no worse on both and better on one. The
static front is the grid's non-dominated set; a controller that no grid point dominates and that
dominates some point of the front lies below the front (better), one that neither dominates nor is dominated
lies on it, and one that some grid point dominates lies above it (worse). The positions read the means; the
paired verdicts (``analysis.tables.verdict``, by seed) say which grid points beat each controller, and which it beats,
with 95 % intervals.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from asnmpc.analysis.tables import mean_ci, paired_axes, verdict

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


def paired_dominance(grid_runs: pd.DataFrame, runs: pd.DataFrame) -> tuple[list[str], list[str]]:
    """The grid points whose paired verdict against the one controller of ``runs`` is ``better`` (they beat it),
    and those whose verdict is ``worse`` (it beats them), over the seeds both have."""
    beaten_by, beats = [], []
    for g, r in grid_runs.groupby("controller", sort=True):
        paired = r.merge(runs[["seed", X, Y]], on="seed", suffixes=("", "_ref"))
        if len(paired) < 2:  # no interval, so no verdict
            continue
        (_, g_lo, g_hi), (_, d_lo, d_hi) = paired_axes(paired)
        v = verdict(g_lo, g_hi, d_lo, d_hi)
        if v == "better":
            beaten_by.append(g)
        elif v == "worse":
            beats.append(g)
    return beaten_by, beats


def pareto_table(grid_runs: pd.DataFrame, other_runs: pd.DataFrame) -> pd.DataFrame:
    """The grid's points with ``position`` ``on`` (the front) or ``above``, then the other controllers' with their
    ``position`` and the grid points that beat them (``beaten_by``) and that they beat (``beats``) by the paired
    verdict, each joined by ``;``."""
    grid = points(grid_runs, "static grid")
    on = set(front(grid).controller)
    grid["position"] = ["on" if c in on else "above" for c in grid.controller]
    others = points(other_runs, "compared")
    others["position"] = [position(r, grid) for _, r in others.iterrows()]
    dominance = [paired_dominance(grid_runs, other_runs[other_runs.controller == c]) for c in others.get("controller", [])]
    others["beaten_by"] = [";".join(b) for b, _ in dominance]
    others["beats"] = [";".join(w) for _, w in dominance]
    return pd.concat([grid, others], ignore_index=True)
