"""``asnmpc hotspots``: per-bin counts against the run metrics, hotspot segments and the max |e_lat| near them
on logs whose violations and largest errors are placed by hand, and the command's files."""

from __future__ import annotations

import json
import sys

import numpy as np
import pandas as pd
import pytest

from asnmpc import cli
from asnmpc.analysis.hotspots import bin_profile, coverage, load_runs, segment_table, segments
from asnmpc.sim.metrics import summarize

LAP_M = 500.0
H_TOLERANCE = 0.02


def _log(rng: np.random.Generator, violated: list[tuple[float, float]], s_max: float, laps: float = 1.2) -> pd.DataFrame:
    """A run over ``laps`` laps at 0.25 m a step: h above 1.02 on the ``violated`` spans of s and 0.5-1.0 elsewhere,
    |e_lat| below 0.5 m except 2 m at ``s_max``."""
    travelled = np.arange(0.0, laps * LAP_M, 0.25)
    s = travelled % LAP_M
    h = rng.uniform(0.5, 1.0, len(s))
    for a, b in violated:
        h[(s >= a) & (s < b)] = rng.uniform(1.03, 1.3, int(((s >= a) & (s < b)).sum()))
    e_lat = rng.uniform(-0.5, 0.5, len(s))
    e_lat[np.argmin(np.abs(travelled - s_max))] = -2.0
    n = len(s)
    return pd.DataFrame({"t": np.arange(n) * 0.02, "s": s, "h": h, "e_lat": e_lat, "e_v": np.zeros(n), "ref_v": np.full(n, 12.0),
                         "status": ["ok"] * n, "solve_ms": np.ones(n)})


def _study(folder, logs: dict[tuple[str, int], pd.DataFrame]):
    """An eval folder's jobs: each log with its summary (``sim.metrics.summarize``) and config."""
    for (controller, seed), log in logs.items():
        job = folder / "jobs" / f"{controller}__inaccurate__ring__s{seed}"
        job.mkdir(parents=True)
        log.to_parquet(job / "log.parquet", index=False)
        # agent intervals of 0.5 x 10 x 0.1 s = 0.5 s: 25 steps of 0.02 s, 6.25 m at 0.25 m a step
        (job / "config.yaml").write_text(f"sim:\n  h_tolerance: {H_TOLERANCE}\n  dt: 0.02\nrl:\n  switch_fraction: 0.5\n"
                                         "controller:\n  mpc:\n    N: 10\n    Ts: 0.1\n")
        summary = summarize(log, "duration", None, H_TOLERANCE)
        (job / "summary.json").write_text(json.dumps({"controller": controller, "scenario": "inaccurate", "track": "ring", "seed": seed, **summary}))


def test_bins_conserve_the_violation_count_of_every_run(tmp_path):
    rng = np.random.default_rng(3)
    logs = {(c, seed): _log(rng, [tuple(sorted(rng.uniform(0, LAP_M, 2)))], rng.uniform(0, LAP_M), laps=rng.uniform(0.5, 1.9))
            for c in ("a", "b") for seed in range(4)}
    _study(tmp_path, logs)
    bins = bin_profile(load_runs(tmp_path), bin_m=rng.uniform(5, 40))
    for c in ("a", "b"):
        expected = sum(summarize(log, "duration", None, H_TOLERANCE)["constraint_violations"] for (name, _), log in logs.items() if name == c)
        assert bins.loc[bins.controller == c, "violation_steps"].sum() == expected
        assert bins.loc[bins.controller == c, "max_runs"].sum() == 4


def test_segments_and_the_max_error_near_them(tmp_path):
    rng = np.random.default_rng(0)
    # a: violations at 100-140 m (three quarters) and 300-310 m; maxima 30 m after the first, then 20 m before it (80 m after the lap's end),
    # then just past the lap's end after a violation at 480-500 m. b: no violations.
    logs = {("a", 0): _log(rng, [(100, 140), (300, 310)], 170.0), ("a", 1): _log(rng, [(100, 140)], 80.0),
            ("a", 2): _log(rng, [(100, 140), (480, 500)], LAP_M + 20.0), ("b", 0): _log(rng, [], 120.0)}
    _study(tmp_path, logs)
    runs = load_runs(tmp_path)
    bins = bin_profile(runs, bin_m=20.0)
    assert segments(bins[bins.controller == "a"], share=0.5) == [(100.0, 140.0)]
    assert segments(bins[bins.controller == "a"], share=1.0) == [(100.0, 140.0), (300.0, 320.0), (480.0, 500.0)]
    assert segments(bins[bins.controller == "b"], share=1.0) == []

    table = segment_table(runs, bins, share=1.0, after_m=60.0, reference="a")
    first = table[(table.controller == "a") & (table.start_m == 100.0)].iloc[0]
    in_first = sum(int(((log.s >= 100) & (log.s < 140) & (log.h > 1 + H_TOLERANCE)).sum()) for (c, _), log in logs.items() if c == "a")
    assert first.violation_steps_per_run == pytest.approx(in_first / 3)
    assert first.runs_max_near == 1  # 170 m is 30 m after 140 m; 80 m lies before 100 m
    wrapped = table[(table.controller == "a") & (table.start_m == 480.0)].iloc[0]
    assert wrapped.runs_max_near == 1  # 20 m into the next lap is 20 m after 500 m
    b_first = table[(table.controller == "b") & (table.start_m == 100.0)].iloc[0]
    assert b_first.violation_steps_per_run == 0 and b_first.runs_max_near == 1  # b's max at 120 m lies inside it
    assert b_first.max_abs_e_lat_inside_m == pytest.approx(2.0)

    cover = coverage(segment_table(runs, bins, share=1.0, after_m=20.0, reference="a"), runs, after_m=20.0).set_index("controller")
    assert cover.loc["a", "violation_share"] == pytest.approx(1.0)
    assert cover.loc["a", "runs_max_near"] == 1  # only the wrapped one is within 20 m


def test_runs_whose_max_falls_in_a_violated_agent_interval(tmp_path):
    rng = np.random.default_rng(2)
    # violations at 100-101 m: steps 400-403, in the interval of steps 400-424 (100-106.25 m) only
    logs = {("a", 0): _log(rng, [(100, 101)], 105.0), ("a", 1): _log(rng, [(100, 101)], 107.0), ("a", 2): _log(rng, [(100, 101)], 99.0)}
    _study(tmp_path, logs)
    runs = load_runs(tmp_path)
    assert {r.interval_steps for r in runs} == {25}
    cover = coverage(segment_table(runs, bin_profile(runs, 20.0), 1.0, 0.0), runs, 0.0)
    assert cover.runs_max_in_violated_interval.tolist() == [1]  # 105 m shares the interval; 107 m and 99 m do not


def test_the_command_writes_its_tables_and_figure_and_nothing_on_bad_input(tmp_path, monkeypatch, capsys):
    rng = np.random.default_rng(1)
    _study(tmp_path, {("a", s): _log(rng, [(200, 230)], 240.0) for s in range(2)})
    monkeypatch.setattr(sys, "argv", ["asnmpc", "hotspots", str(tmp_path), "--share", "1.5"])
    with pytest.raises(SystemExit) as exit_:
        cli.main()
    assert exit_.value.code == 2 and "--share" in capsys.readouterr().err
    assert not (tmp_path / "hotspots.csv").exists() and not (tmp_path / "plots").exists()

    monkeypatch.setattr(sys, "argv", ["asnmpc", "hotspots", str(tmp_path)])
    with pytest.raises(SystemExit) as exit_:
        cli.main()
    assert exit_.value.code == 0
    table = pd.read_csv(tmp_path / "hotspots.csv")
    assert list(zip(table.start_m, table.end_m)) == [(200.0, 240.0)]
    assert (table.runs_max_near == 2).all()
    assert len(pd.read_csv(tmp_path / "hotspot_bins.csv")) == 25
    assert (tmp_path / "plots" / "hotspots_inaccurate_ring.png").stat().st_size > 0
    assert "200-240" in capsys.readouterr().out
