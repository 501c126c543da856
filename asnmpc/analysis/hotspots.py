"""Where along the track a study's constraint violations and largest lateral errors lie, from its job logs.

The track is cut into bins of ``bin_m`` metres of arc length s. Per controller, scenario and track, a bin counts
the true-h violation steps (h > 1 + ``sim.h_tolerance``, as ``constraint_violations``) and the runs whose max |e_lat|
lies in it. The hotspots are the fewest bins that hold ``share`` of the violation steps, merged into contiguous
segments; each segment gets, per controller, its violation steps per run, the mean over runs of the largest |e_lat|
inside it, and the runs whose max |e_lat| lies in it or at most ``after_m`` after its end. Per controller, the runs
whose max |e_lat| falls in an agent interval with a violation count too: the paper's reward gives such an interval a
fixed value, whatever its error.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from omegaconf import OmegaConf

from asnmpc.analysis.tables import finished_jobs
from asnmpc.atomic import write_atomic
from asnmpc.errors import UserError
from asnmpc.rl.env import switch_steps

COLUMNS = ["s", "h", "e_lat", "ref_v"]
GROUP = ["scenario", "track", "controller"]


@dataclass(frozen=True)
class Run:
    """One job's log (``COLUMNS``) with its labels and violation limit."""
    controller: str
    scenario: str
    track: str
    seed: int
    h_limit: float  # 1 + sim.h_tolerance
    interval_steps: int  # closed-loop steps of one agent interval (``rl.env.switch_steps``), from the run's start
    log: pd.DataFrame


def load_runs(folder: Path) -> list[Run]:
    """The finished jobs of an ``eval``, ``ablate`` or ``agents select`` folder (each with summary.json,
    log.parquet and config.yaml)."""
    runs = []
    for job in finished_jobs(folder):
        missing = [name for name in ("log.parquet", "config.yaml") if not (job / name).is_file()]
        if missing:
            raise UserError(f"{job}: no {' or '.join(missing)} (expected each finished job's log and config)")
        summary = json.loads((job / "summary.json").read_text())
        cfg = OmegaConf.load(job / "config.yaml")
        interval = switch_steps(cfg.rl.switch_fraction, cfg.controller.mpc.N, cfg.controller.mpc.Ts, cfg.sim.dt)
        runs.append(Run(summary["controller"], summary["scenario"], summary["track"], int(summary["seed"]), 1.0 + float(cfg.sim.h_tolerance),
                        interval, pd.read_parquet(job / "log.parquet", columns=COLUMNS)))
    return runs


def bin_profile(runs: list[Run], bin_m: float) -> pd.DataFrame:
    """Per (scenario, track, controller, bin): ``start_m``, ``end_m``, ``violation_steps`` (summed over the runs),
    ``max_runs`` (runs whose max |e_lat| lies in the bin), ``runs``. The bins of a track cover [0, its largest s]."""
    length = _lap_lengths(runs)
    rows = []
    for key, group in _grouped(runs).items():
        n_bins = int(length[key[1]] // bin_m) + 1
        violations, maxima = np.zeros(n_bins, int), np.zeros(n_bins, int)
        for r in group:
            index = (r.log["s"].to_numpy() // bin_m).astype(int)
            violated = r.log["h"].to_numpy() > r.h_limit
            violations += np.bincount(index[violated], minlength=n_bins)
            maxima[int(_s_of_max(r) // bin_m)] += 1
        edges = np.arange(n_bins + 1) * bin_m
        rows.append(pd.DataFrame({"scenario": key[0], "track": key[1], "controller": key[2], "start_m": edges[:-1], "end_m": edges[1:],
                                  "violation_steps": violations, "max_runs": maxima, "runs": len(group)}))
    return pd.concat(rows, ignore_index=True)


def segments(bins: pd.DataFrame, share: float) -> list[tuple[float, float]]:
    """The fewest bins (by violation steps, most first) that hold ``share`` of ``bins``' violation steps, merged
    into contiguous (start_m, end_m) segments in order of s; none without violations."""
    steps = bins.groupby("start_m")["violation_steps"].sum()
    if steps.sum() == 0:
        return []
    ranked = steps.sort_values(ascending=False, kind="stable")
    taken = ranked.index[: int(np.searchsorted(ranked.cumsum().to_numpy(), share * steps.sum() - 1e-9)) + 1]
    width = float(bins["end_m"].iloc[0] - bins["start_m"].iloc[0])
    merged: list[list[float]] = []
    for start in sorted(taken):
        if merged and np.isclose(merged[-1][1], start):
            merged[-1][1] = start + width
        else:
            merged.append([start, start + width])
    return [(a, b) for a, b in merged]


def segment_table(runs: list[Run], bins: pd.DataFrame, share: float, after_m: float, reference: str | None = None) -> pd.DataFrame:
    """Per (scenario, track): the ``segments`` of ``reference``'s violations (or of all controllers' together), and
    per controller and segment its violation steps per run and share of its violation steps, the mean of each run's
    largest |e_lat| inside the segment, the runs whose max |e_lat| lies in it or at most ``after_m`` after its end
    (``runs_max_near``, modulo the lap), and the median reference speed there."""
    grouped, length = _grouped(runs), _lap_lengths(runs)
    rows = []
    for (sc, tr), b in bins.groupby(["scenario", "track"]):
        chosen = b if reference is None else b[b.controller == reference]
        for start, end in segments(chosen, share):
            for c in sorted(set(b.controller)):
                group = grouped[(sc, tr, c)]
                inside = [r.log[(r.log["s"] >= start) & (r.log["s"] < end)] for r in group]
                mine = b[b.controller == c]
                centre = (mine["start_m"] + mine["end_m"]) / 2  # the segment is a union of whole bins
                total = int(mine["violation_steps"].sum())
                steps = int(mine.loc[(centre > start) & (centre < end), "violation_steps"].sum())
                rows.append({"scenario": sc, "track": tr, "controller": c, "start_m": start, "end_m": end,
                             "ref_v_median_mps": float(np.median(np.concatenate([log["ref_v"].to_numpy() for log in inside]))),
                             "violation_steps_per_run": steps / len(group), "violation_share": steps / total if total else float("nan"),
                             "max_abs_e_lat_inside_m": float(np.nanmean([np.abs(log["e_lat"]).max() for log in inside])),  # runs that got there
                             "runs_max_near": int(_near(group, [(start, end)], after_m, length[tr]).sum()), "runs": len(group)})
    return pd.DataFrame(rows, columns=["scenario", "track", "controller", "start_m", "end_m", "ref_v_median_mps", "violation_steps_per_run",
                                       "violation_share", "max_abs_e_lat_inside_m", "runs_max_near", "runs"])


def coverage(table: pd.DataFrame, runs: list[Run], after_m: float) -> pd.DataFrame:
    """Per (scenario, track, controller): the segments, the share of the violation steps they hold, the runs whose
    max |e_lat| lies in one of them or at most ``after_m`` after it, and the runs whose max |e_lat| falls in an agent
    interval with a violation."""
    grouped, length = _grouped(runs), _lap_lengths(runs)
    rows = []
    for (sc, tr, c), g in table.groupby(GROUP):
        group = grouped[(sc, tr, c)]
        near = _near(group, list(zip(g.start_m, g.end_m)), after_m, length[tr])
        rows.append({"scenario": sc, "track": tr, "controller": c, "segments": ", ".join(f"{a:g}-{b:g}" for a, b in zip(g.start_m, g.end_m)),
                     "violation_share": float(g.violation_share.sum()), "runs_max_near": int(near.sum()),
                     "runs_max_in_violated_interval": sum(_max_in_violated_interval(r) for r in group), "runs": len(group)})
    return pd.DataFrame(rows)


def write(folder: Path, bin_m: float, share: float, after_m: float, reference: str | None = None) -> tuple[pd.DataFrame, list[Path]]:
    """``hotspots.csv`` (``segment_table``), ``hotspot_bins.csv`` (``bin_profile``) and one figure per scenario and
    track (``plots/hotspots_<scenario>_<track>.png``) in ``folder``, each atomically; returns ``coverage`` and the
    figures. Bad input raises before anything is written."""
    from asnmpc.analysis import plots

    if not bin_m > 0:
        raise UserError(f"--bin-m: expected a bin length > 0 m, got {bin_m:g}")
    if not 0 < share <= 1:
        raise UserError(f"--share: expected a share of the violation steps in (0, 1], got {share:g}")
    if not after_m >= 0:
        raise UserError(f"--after-m: expected a distance >= 0 m, got {after_m:g}")
    runs = load_runs(folder)
    controllers = sorted({r.controller for r in runs})
    if reference is not None and reference not in controllers:
        raise UserError(f"--reference {reference}: expected one of the folder's controllers ({', '.join(controllers)})")
    bins = bin_profile(runs, bin_m)
    table = segment_table(runs, bins, share, after_m, reference)
    cover = coverage(table, runs, after_m)
    write_atomic(Path(folder) / "hotspots.csv", lambda p: table.to_csv(p, index=False))
    write_atomic(Path(folder) / "hotspot_bins.csv", lambda p: bins.to_csv(p, index=False))
    figures = []
    for (sc, tr), b in bins.groupby(["scenario", "track"]):
        spans = table.loc[(table.scenario == sc) & (table.track == tr), ["start_m", "end_m"]].drop_duplicates()
        figures.append(plots.hotspots(b, list(spans.itertuples(index=False, name=None)), Path(folder) / "plots" / f"hotspots_{sc}_{tr}.png"))
    return cover, figures


def _s_of_max(run: Run) -> float:
    """The arc length (m) where the run's |e_lat| is largest."""
    return float(run.log["s"].iloc[int(np.argmax(np.abs(run.log["e_lat"].to_numpy())))])


def _max_in_violated_interval(run: Run) -> bool:
    """Whether the agent interval (``interval_steps`` long, from the run's first step) that holds the run's max
    |e_lat| has a true-h violation."""
    first = int(np.argmax(np.abs(run.log["e_lat"].to_numpy()))) // run.interval_steps * run.interval_steps
    return bool((run.log["h"].to_numpy()[first:first + run.interval_steps] > run.h_limit).any())


def _near(group: list[Run], spans: list[tuple[float, float]], after_m: float, length_m: float) -> np.ndarray:
    """Per run: whether its max |e_lat| lies in one of ``spans`` or at most ``after_m`` after it, modulo the lap."""
    s_max = np.array([_s_of_max(r) for r in group])
    near = np.zeros(len(group), bool)
    for start, end in spans:
        near |= (s_max - start) % length_m < end - start + after_m
    return near


def _lap_lengths(runs: list[Run]) -> dict[str, float]:
    """Per track, the largest s (m) of its runs: the lap length, as s starts again at 0 after a lap."""
    return {tr: max(float(r.log["s"].max()) for r in runs if r.track == tr) for tr in {r.track for r in runs}}


def _grouped(runs: list[Run]) -> dict[tuple[str, str, str], list[Run]]:
    out: dict[tuple[str, str, str], list[Run]] = {}
    for r in runs:
        out.setdefault((r.scenario, r.track, r.controller), []).append(r)
    return out
