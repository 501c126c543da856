"""The static front and the position of a controller from it, on points whose answer is known."""

import json
import sys

import numpy as np
import pandas as pd
import pytest

from asnmpc.analysis.pareto import front, paired_dominance, pareto_table, position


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


def _seeded(points):
    """Ten seeds per controller around a shared per-seed noise, each controller at its own offset (violations, m)."""
    noise = np.random.default_rng(7).normal(size=(10, 2)) * [3.0, 0.1]
    return pd.DataFrame([{"controller": c, "seed": s, "constraint_violations": 20 + dv + noise[s, 0], "max_abs_e_lat_m": 1.2 + de + noise[s, 1]}
                         for c, (dv, de) in points.items() for s in range(10)])


def test_the_paired_verdicts_name_the_grid_points_that_beat_a_controller_and_that_it_beats():
    grid = _seeded({"dominates": (-4.0, -0.05), "dominated": (3.0, 0.0), "trade": (-8.0, 0.1), "same": (0.0, 0.0)})
    x = _seeded({"x": (0.0, 0.0)})
    assert paired_dominance(grid, x) == (["dominates"], ["dominated"])
    t = pareto_table(grid, x).set_index("controller")
    assert t.loc["x", "beaten_by"] == "dominates" and t.loc["x", "beats"] == "dominated" and t.loc["x", "position"] == "above"


def test_the_front_command_places_each_scenarios_controllers_and_writes_nothing_without_a_grid(tmp_path, monkeypatch, capsys):
    from asnmpc import cli
    from asnmpc.sim.metrics import SUMMARY_KEYS

    def study(points, scenario):
        for r in _seeded(points).itertuples():
            job = tmp_path / "jobs" / f"{r.controller}__{scenario}__ring__s{r.seed}"
            job.mkdir(parents=True)
            summary = {**dict.fromkeys(SUMMARY_KEYS, 0), "stop_reason": "duration", "lap_completed": True,
                       "constraint_violations": r.constraint_violations, "max_abs_e_lat_m": r.max_abs_e_lat_m}
            (job / "summary.json").write_text(json.dumps({"controller": r.controller, "scenario": scenario, "track": "ring", "seed": r.seed, **summary}))

    study({"asnmpc": (0.0, 0.0)}, "accurate")
    monkeypatch.setattr(sys, "argv", ["asnmpc", "front", str(tmp_path)])
    with pytest.raises(SystemExit) as exit_:
        cli.main()
    assert exit_.value.code == 2 and "ssnmpc-k<kappa>-n<n_u>" in capsys.readouterr().err
    assert not (tmp_path / "front.csv").exists() and not (tmp_path / "plots").exists()

    study({"ssnmpc-k0.2-n25": (-4.0, -0.05), "ssnmpc-k0.9-n25": (-15.0, 0.3), "asnmpc": (0.0, 0.0)}, "inaccurate")
    with pytest.raises(SystemExit) as exit_:
        cli.main()
    assert exit_.value.code == 0
    t = pd.read_csv(tmp_path / "front.csv", keep_default_na=False)
    assert set(t.scenario) == {"inaccurate"}  # the accurate runs have no grid
    row = t[t.controller == "asnmpc"].iloc[0]
    assert row.position == "above" and row.beaten_by == "ssnmpc-k0.2-n25" and row.beats == ""
    assert set(t[t.kind == "static grid"].position) == {"on"}
    assert (tmp_path / "plots" / "front_inaccurate_ring.png").stat().st_size > 0
    assert "static front, inaccurate on ring: ssnmpc-k0.9-n25, ssnmpc-k0.2-n25" in capsys.readouterr().out
