"""Result tables from job folders: per-run rows, aggregates with confidence intervals, paired gains."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from asnmpc.errors import UserError, read_json
from asnmpc.sim.metrics import SUMMARY_KEYS

KEYS = ["controller", "scenario", "track", "seed"]
REFERENCE = "ssnmpc"  # the controller gains are paired against unless told otherwise
METRICS = [k for k in SUMMARY_KEYS if k not in ("stop_reason", "lap_completed", "lap_time_s")]
# The run's sum of the paper's interval reward (Eq. 6, what the agent is trained on), for the runs through the
# RL environment (every SNMPC); absent for the NMPC.
RETURN = "episode_return"
ORACLE_COLUMNS = ["interval", "t_s", "s_m", "kappa", "n_u", "score", "chosen"]  # an oracle job's oracle.csv
# A study's oracle jobs' tables in one, gzip-compressed: a 10-seed ceiling study's holds about 90,000 candidates,
# 10 MB as plain CSV and a tenth of it compressed (``pandas.read_csv`` reads it as it is).
ORACLE_TABLE = "oracle.csv.gz"


def finished_jobs(folder: Path) -> list[Path]:
    """The job folders (with summary.json) of an ``eval``, ``ablate`` or ``agents select`` folder; none is a user's mistake."""
    jobs = sorted(p.parent for p in Path(folder).glob("jobs/*/summary.json"))
    if not jobs:
        raise UserError(f"{folder}: no finished jobs (expected a folder of asnmpc eval, ablate or agents select, with jobs/*/summary.json)")
    return jobs


REDO = "delete that job's folder and finish the study with --resume (and the options it was started with) to run it again"


def job_summary(path: Path) -> dict:
    """A job's ``summary.json``; a damaged one is a ``UserError`` that names it and says how to run the job again."""
    try:
        summary = read_json(path, "controller")
    except UserError as e:
        raise UserError(f"{e}; {REDO}") from None
    if missing := [k for k in KEYS if k not in summary]:
        raise UserError(f"{path}: damaged, without {', '.join(missing)}; {REDO}")
    return summary


def collect_runs(jobs_dir: Path) -> pd.DataFrame:
    """One row per finished job: controller, scenario, track, seed, then the summary keys."""
    rows = [job_summary(p) for p in sorted(Path(jobs_dir).glob("*/summary.json"))]
    if not rows:
        return pd.DataFrame(columns=[*KEYS, *SUMMARY_KEYS])
    df = pd.DataFrame(rows)
    extra = [c for c in df.columns if c not in KEYS and c not in SUMMARY_KEYS]
    return df[[*KEYS, *SUMMARY_KEYS, *extra]].sort_values(KEYS).reset_index(drop=True)


def collect_oracle(jobs_dir: Path) -> pd.DataFrame:
    """The oracle jobs' ``oracle.csv`` tables in one, each row with its job's controller, scenario, track and seed
    (empty without an oracle job)."""
    tables = []
    for path in sorted(Path(jobs_dir).glob("*/oracle.csv")):
        if (path.parent / "summary.json").is_file():
            job = job_summary(path.parent / "summary.json")
            try:
                table = pd.read_csv(path)
            except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as e:
                raise UserError(f"{path}: damaged, not a CSV table ({str(e).splitlines()[0]}); {REDO}") from None
            if missing := [c for c in ORACLE_COLUMNS if c not in table.columns]:
                raise UserError(f"{path}: damaged, without the columns {', '.join(missing)}; {REDO}")
            tables.append(table.assign(**{k: job[k] for k in KEYS}))
    if not tables:
        return pd.DataFrame()
    table = pd.concat(tables, ignore_index=True)
    return table[[*KEYS, *[c for c in table.columns if c not in KEYS]]]


def mean_ci(x: np.ndarray) -> tuple[float, float]:
    """Mean and the half-width of a t-based 95 % confidence interval (nan for one value)."""
    from scipy import stats

    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    if len(x) == 0:
        return float("nan"), float("nan")
    if len(x) == 1:
        return float(x[0]), float("nan")
    return float(x.mean()), float(stats.t.ppf(0.975, len(x) - 1) * x.std(ddof=1) / np.sqrt(len(x)))


def paired_interval(samples: tuple[np.ndarray, ...], statistic, n: int = 5000, seed: int = 0) -> tuple[float, float]:
    """The paired bootstrap 95 % percentile interval of ``statistic(*samples, axis)`` over seeds
    (``scipy.stats.bootstrap``, the samples' seeds resampled jointly)."""
    from scipy import stats

    ci = stats.bootstrap(samples, statistic, paired=True, vectorized=True, n_resamples=n, confidence_level=0.95, method="percentile",
                         random_state=np.random.default_rng(seed)).confidence_interval
    return float(ci.low), float(ci.high)


def _paired(base: np.ndarray, other: np.ndarray, statistic, n: int, seed: int) -> tuple[float, float, float]:
    """``statistic(base, other)`` over paired seeds and its ``paired_interval`` (nan for one seed)."""
    base, other = np.asarray(base, float), np.asarray(other, float)
    value = float(statistic(base, other))
    if len(base) < 2:
        return value, float("nan"), float("nan")
    return (value, *paired_interval((base, other), statistic, n, seed))


def _gain(b: np.ndarray, o: np.ndarray, axis: int = -1) -> np.ndarray:
    mb = b.mean(axis=axis)
    return 100.0 * (mb - o.mean(axis=axis)) / mb


def _difference(b: np.ndarray, o: np.ndarray, axis: int = -1) -> np.ndarray:
    return o.mean(axis=axis) - b.mean(axis=axis)


def paired_bootstrap(base: np.ndarray, other: np.ndarray, n: int = 5000, seed: int = 0) -> tuple[float, float, float]:
    """Improvement of ``other`` over ``base`` in % of the mean (positive = smaller), with a paired
    bootstrap 95 % percentile interval over seeds (``paired_interval``)."""
    return _paired(base, other, _gain, n, seed)


def paired_difference(base: np.ndarray, other: np.ndarray, n: int = 5000, seed: int = 0) -> tuple[float, float, float]:
    """Mean of ``other - base`` over seeds, with its paired bootstrap 95 % percentile interval."""
    return _paired(base, other, _difference, n, seed)


def verdict(gain_lo: float, gain_hi: float, diff_lo: float, diff_hi: float) -> str:
    """A controller against the reference on both axes at once, from the paired 95 % intervals of its gain in
    max |e_lat| (%, positive: it tracks closer) and of its difference in true-h violations per run (negative:
    fewer). An axis counts where its interval excludes zero. ``better``: better on one axis and worse on none;
    ``worse``: the reverse; ``trade-off``: better on one, worse on the other; ``no difference``: neither.
    Empty without intervals (the reference itself, one seed)."""
    if np.isnan([gain_lo, gain_hi, diff_lo, diff_hi]).any():
        return ""
    tracking = int(gain_lo > 0) - int(gain_hi < 0)
    constraints = int(diff_hi < 0) - int(diff_lo > 0)
    if tracking * constraints < 0:
        return "trade-off"
    if tracking + constraints > 0:
        return "better"
    return "worse" if tracking + constraints < 0 else "no difference"


def paired_axes(paired: pd.DataFrame) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """From runs merged by seed with the reference's columns suffixed ``_ref``: the gain in max |e_lat| (%) and the
    difference in true-h violations per run, each (value, 95 % lo, hi) by the paired bootstrap; ``verdict`` reads them."""
    gain = paired_bootstrap(paired["max_abs_e_lat_m_ref"].to_numpy(), paired["max_abs_e_lat_m"].to_numpy())
    diff = paired_difference(paired["constraint_violations_ref"].to_numpy(), paired["constraint_violations"].to_numpy())
    return gain, diff


def with_interval(value: float, lo: float, hi: float, spec: str = ".1f", unit: str = "") -> str:
    """``value unit [lo, hi]`` in ``spec``; empty for no value (nan), no interval for one seed."""
    if np.isnan(value):
        return ""
    return f"{value:{spec}}{unit}" + ("" if np.isnan(lo) else f" [{lo:.1f}, {hi:.1f}]")


def summarize(runs: pd.DataFrame, reference: str = REFERENCE) -> pd.DataFrame:
    """Aggregate per (controller, scenario, track): mean and CI of each metric and of the episode return, completed
    laps, stops, and, paired by seed against ``reference`` (seeds both have), the improvement in max |e_lat| (%), the
    difference in true-h violations per run (this controller's minus the reference's), their ``verdict``, and the
    difference in the episode return (NaN where either run has none: the NMPC, or a folder from before it was kept)."""
    out = []
    runs = runs if RETURN in runs else runs.assign(**{RETURN: np.nan})
    for (c, sc, tr), g in runs.groupby(["controller", "scenario", "track"], sort=True):
        row = {"controller": c, "scenario": sc, "track": tr, "seeds": len(g), "reference": reference}
        for m in METRICS:
            mean, ci = mean_ci(g[m].to_numpy(dtype=float))
            row[m] = mean
            row[f"{m}_ci95"] = ci
        row["laps_completed"] = int(g["lap_completed"].sum())
        row["early_stops"] = ";".join(sorted(set(g.loc[g["stop_reason"] != "duration", "stop_reason"]))) or ""
        row[RETURN], row[f"{RETURN}_ci95"] = mean_ci(g[RETURN].to_numpy(dtype=float))
        ref = runs[(runs.controller == reference) & (runs.scenario == sc) & (runs.track == tr)]
        paired = g.merge(ref[["seed", "max_abs_e_lat_m", "constraint_violations", RETURN]], on="seed", suffixes=("", "_ref"))
        gain = diff = ret = (np.nan, np.nan, np.nan)
        if len(paired) and c != reference:
            gain, diff = paired_axes(paired)
            both = paired[[f"{RETURN}_ref", RETURN]].astype(float).dropna()
            if len(both):
                ret = paired_difference(both[f"{RETURN}_ref"].to_numpy(), both[RETURN].to_numpy())
        row.update(zip(("improvement_max_e_lat_pct", "improvement_ci_lo", "improvement_ci_hi"), gain))
        row.update(zip(("violations_diff", "violations_diff_ci_lo", "violations_diff_ci_hi"), diff))
        row.update(zip(("return_diff", "return_diff_ci_lo", "return_diff_ci_hi"), ret))
        row["verdict"] = verdict(gain[1], gain[2], diff[1], diff[2])
        out.append(row)
    return pd.DataFrame(out)


ESTIMATED = "-est"  # suffix of a controller that assumes the online noise estimate (``ssnmpc-est`` for ``ssnmpc``)


def recovery(runs: pd.DataFrame, accurate: str = "accurate", n: int = 5000, seed: int = 0) -> pd.DataFrame:
    """How much of the inaccurate assumption's loss the online estimate wins back, per controller ``X-est``
    with its ``X`` in the runs, per track and ``inaccurate*`` scenario (the accurate one's noise, another
    assumption):

        recovered = (e(X, scenario) - e(X-est, scenario)) / (e(X, scenario) - e(X, accurate)),

    e the mean max |e_lat| over the seeds all three runs have (100 % is the accurate assumption's
    tracking), with a paired bootstrap 95 % interval over those seeds. An assumption that is too low
    loses in constraint violations rather than tracking (a negative gap), so the three runs' mean
    true-h violations come with it."""

    def fraction(inacc: np.ndarray, est: np.ndarray, acc: np.ndarray, axis: int = -1) -> np.ndarray:
        m = inacc.mean(axis=axis)
        return 100.0 * (m - est.mean(axis=axis)) / (m - acc.mean(axis=axis))

    rows = []
    indexed = runs.set_index(["controller", "scenario", "track", "seed"])
    e, v = indexed["max_abs_e_lat_m"], indexed["constraint_violations"]
    for c in sorted(set(runs.controller)):
        base = c[: -len(ESTIMATED)]
        if not c.endswith(ESTIMATED) or base not in set(runs.controller):
            continue
        for (sc, tr), g in runs[(runs.controller == c) & runs.scenario.str.startswith("inaccurate")].groupby(["scenario", "track"]):
            seeds = [s for s in g.seed if (base, sc, tr, s) in e.index and (base, accurate, tr, s) in e.index]
            if not seeds:
                continue
            runs_of = ((base, sc), (c, sc), (base, accurate))
            inacc, est, acc = (np.array([e[(name, scen, tr, s)] for s in seeds]) for name, scen in runs_of)
            viol = [float(np.mean([v[(name, scen, tr, s)] for s in seeds])) for name, scen in runs_of]
            row = {"controller": c, "reference": base, "scenario": sc, "track": tr, "seeds": len(seeds), "gap_m": inacc.mean() - acc.mean(),
                   "recovered_m": inacc.mean() - est.mean(), "recovered_pct": float(fraction(inacc, est, acc)),
                   "violations_inaccurate": viol[0], "violations_estimated": viol[1], "violations_accurate": viol[2]}
            lo, hi = paired_interval((inacc, est, acc), fraction, n, seed) if len(seeds) > 1 else (np.nan, np.nan)
            rows.append({**row, "recovered_ci_lo": lo, "recovered_ci_hi": hi})
    return pd.DataFrame(rows, columns=["controller", "reference", "scenario", "track", "seeds", "gap_m", "recovered_m", "recovered_pct",
                                       "recovered_ci_lo", "recovered_ci_hi", "violations_inaccurate", "violations_estimated", "violations_accurate"])
