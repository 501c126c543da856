"""The static front and the position of a controller from it, on points whose answer is known."""

import pandas as pd

from asnmpc.analysis.pareto import front, pareto_table, position


def _runs(points):
    return pd.DataFrame([{"controller": c, "seed": s, "constraint_violations": v, "max_abs_e_lat_m": e}
                         for c, pts in points.items() for s, (v, e) in enumerate(pts)])


GRID = {"a": [(0.0, 3.0)], "b": [(5.0, 2.0)], "c": [(10.0, 1.0)], "d": [(6.0, 2.5)], "e": [(10.0, 2.0)]}


def test_the_front_is_the_non_dominated_set():
    t = pareto_table(_runs(GRID), _runs({}).reindex(columns=["controller", "seed", "constraint_violations", "max_abs_e_lat_m"]))
    assert list(front(t).controller) == ["a", "b", "c"]
    assert dict(zip(t.controller, t.position)) == {"a": "on", "b": "on", "c": "on", "d": "above", "e": "above"}


def test_positions_from_the_front():
    grid = pareto_table(_runs(GRID), _runs({"x": [(4.0, 1.5)]}))
    others = pareto_table(_runs(GRID), _runs({"better": [(4.0, 1.5)], "worse": [(7.0, 2.6)], "level": [(3.0, 2.5)], "tie": [(5.0, 2.0)]}))
    got = dict(zip(others.controller, others.position))
    assert got["better"] == "below" and got["worse"] == "above" and got["level"] == "on" and got["tie"] == "on"
    assert position(grid.iloc[-1], grid[grid.kind == "static grid"]) == "below"


def test_means_and_intervals_over_seeds():
    t = pareto_table(_runs({"g": [(1.0, 1.0), (3.0, 2.0)]}), _runs({"x": [(2.0, 1.0), (2.0, 1.0), (2.0, 1.0)]}))
    g = t.set_index("controller")
    assert g.loc["g", "constraint_violations"] == 2.0 and g.loc["g", "max_abs_e_lat_m"] == 1.5 and g.loc["g", "seeds"] == 2
    assert g.loc["x", "max_abs_e_lat_m_ci95"] == 0.0
