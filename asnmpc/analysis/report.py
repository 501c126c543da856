"""``report.md`` of an ablation: our numbers beside the paper's claims, from ``runs.csv`` / ``summary.csv``."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from asnmpc.analysis.tables import REFERENCE, paired_bootstrap, summarize, with_interval

# (claim, paper value in %), as stated in the paper's Section V.
PAPER = {
    "gain_accurate_monteblanco": 18.73,
    "degradation_nominal_to_accurate": 2.8,
    "gain_inaccurate_monteblanco": 29.3,
    "decline_accurate_to_inaccurate": 23.3,
    "gain_kappa_only_accurate_monteblanco": 18.11,
    "gain_accurate_modena": 31.0,
    "gain_inaccurate_modena": 39.0,
    "gain_accurate_lvms": 28.4,
    "gain_inaccurate_lvms": 31.0,
}


def _max_e(runs: pd.DataFrame, controller: str, scenario: str, track: str) -> pd.Series:
    g = runs[(runs.controller == controller) & (runs.scenario == scenario) & (runs.track == track)]
    return g.set_index("seed")["max_abs_e_lat_m"]


def _gain(runs, controller, scenario, track, reference=REFERENCE):
    a, b = _max_e(runs, reference, scenario, track), _max_e(runs, controller, scenario, track)
    common = a.index.intersection(b.index)
    if len(common) == 0:
        return None
    return paired_bootstrap(a[common].to_numpy(), b[common].to_numpy())


def _change(runs, controller, track, from_sc, to_sc):
    """Relative increase of mean max |e_lat| from one scenario to another (%), paired by seed. A scenario
    run once (a noise-free one: its run does not depend on the seed) pairs with every seed of the other."""
    a, b = _max_e(runs, controller, from_sc, track), _max_e(runs, controller, to_sc, track)
    if len(a) == 1 < len(b):
        a = pd.Series(a.iloc[0], index=b.index)
    elif len(b) == 1 < len(a):
        b = pd.Series(b.iloc[0], index=a.index)
    common = a.index.intersection(b.index)
    if len(common) == 0:
        return None
    g = paired_bootstrap(a[common].to_numpy(), b[common].to_numpy())
    return (-g[0], -g[2], -g[1])


def _fmt(x) -> str:
    if x is None:
        return "n/a (not run)"
    return with_interval(*x, unit=" %")


STANDARD = "asnmpc"  # the standard agent, which each variant agent is judged against
VARIANTS = {  # controller -> what the agent does differently from the standard one
    "asnmpc-robust": "The agent trained under wrong assumptions",
    "asnmpc-tracks": "The agent trained on random layouts",
}


def _variant_section(runs: pd.DataFrame, variant: str) -> list[str]:
    """Markdown lines: a variant agent against the standard one, per scenario and track, on tracking and
    constraints (paired by seed); none when the study ran only one of them."""
    pair = runs[runs.controller.isin([STANDARD, variant])]
    if set(pair.controller) != {STANDARD, variant}:
        return []
    vs = summarize(pair, reference=STANDARD).set_index(["controller", "scenario", "track"])
    lines = ["", f"## {VARIANTS[variant]} (`{variant}`) against the standard agent (`{STANDARD}`)", "",
             f"Paired by seed: the gain in mean max |e_lat| (positive = `{variant}` tracks closer) and the difference in true-h",
             "violations per run (negative = fewer), each with its bootstrap 95 % interval; the verdict counts an axis where",
             "its interval excludes zero (better: better on one, worse on none). Beside it, the difference in the episode",
             "return (the paper's reward, Eq. 6, summed over the run: what the agents are trained on).", "",
             f"| scenario | track | seeds | max abs e_lat (m): {STANDARD}, {variant} | gain | violations per run: {STANDARD}, {variant} | difference | verdict | return difference |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for (sc, tr), r in vs.loc[variant].iterrows():
        std = vs.loc[(STANDARD, sc, tr)]
        gain = with_interval(r.improvement_max_e_lat_pct, r.improvement_ci_lo, r.improvement_ci_hi, unit=" %")
        diff = with_interval(r.violations_diff, r.violations_diff_ci_lo, r.violations_diff_ci_hi, spec="+.1f")
        ret = with_interval(r.return_diff, r.return_diff_ci_lo, r.return_diff_ci_hi, spec="+.1f")
        lines.append(f"| {sc} | {tr} | {r.seeds} | {std.max_abs_e_lat_m:.3f}, {r.max_abs_e_lat_m:.3f} | {gain} | "
                     f"{std.constraint_violations:.1f}, {r.constraint_violations:.1f} | {diff} | {r.verdict} | {ret} |")
    return lines


def write_report(folder: Path, runs: pd.DataFrame, summary: pd.DataFrame, tuned: dict[str, tuple[float, int]] | None = None,
                 pareto: pd.DataFrame | None = None) -> Path:
    """Markdown with the claims table, infeasibility in the feasibility study, the online estimate's
    ``recovery.csv`` (when the folder has one) and the plots. ``tuned``:
    controller name -> (kappa, n_u) of tuned static SNMPCs to compare the agent with; ``pareto``: the
    table of ``analysis.pareto.pareto_table``."""
    rows = [
        ("aSNMPC vs sSNMPC, accurate, Monteblanco", PAPER["gain_accurate_monteblanco"], _gain(runs, "asnmpc", "accurate", "monteblanco")),
        ("aSNMPC degradation nominal -> accurate, Monteblanco", PAPER["degradation_nominal_to_accurate"], _change(runs, "asnmpc", "monteblanco", "nominal", "accurate")),
        ("aSNMPC vs sSNMPC, inaccurate, Monteblanco", PAPER["gain_inaccurate_monteblanco"], _gain(runs, "asnmpc", "inaccurate", "monteblanco")),
        ("aSNMPC decline accurate -> inaccurate, Monteblanco", PAPER["decline_accurate_to_inaccurate"], _change(runs, "asnmpc", "monteblanco", "accurate", "inaccurate")),
        ("kappa-only aSNMPC vs sSNMPC, accurate, Monteblanco", PAPER["gain_kappa_only_accurate_monteblanco"], _gain(runs, "asnmpc-kappa", "accurate", "monteblanco")),
        ("T_u-only aSNMPC vs sSNMPC, accurate, Monteblanco", None, _gain(runs, "asnmpc-uph", "accurate", "monteblanco")),
        ("aSNMPC vs sSNMPC, accurate, Modena", PAPER["gain_accurate_modena"], _gain(runs, "asnmpc", "accurate", "modena")),
        ("aSNMPC vs sSNMPC, inaccurate, Modena", PAPER["gain_inaccurate_modena"], _gain(runs, "asnmpc", "inaccurate", "modena")),
        ("aSNMPC vs sSNMPC, accurate, LVMS", PAPER["gain_accurate_lvms"], _gain(runs, "asnmpc", "accurate", "lvms")),
        ("aSNMPC vs sSNMPC, inaccurate, LVMS", PAPER["gain_inaccurate_lvms"], _gain(runs, "asnmpc", "inaccurate", "lvms")),
    ]
    # Beyond the paper: the two other wrong assumptions, below and above the noise's ranges.
    for sc in ("inaccurate-low", "inaccurate-high"):
        rows.append((f"aSNMPC vs sSNMPC, {sc}, Monteblanco", None, _gain(runs, "asnmpc", sc, "monteblanco")))
        rows.append((f"aSNMPC decline accurate -> {sc}, Monteblanco", None, _change(runs, "asnmpc", "monteblanco", "accurate", sc)))
    # Beyond the paper: the agent against a tuned static SNMPC (``ablate --study static-grid``).
    for name, (kappa, n_u) in sorted((tuned or {}).items()):
        for track in sorted(set(runs.track)):
            rows.append((f"aSNMPC vs tuned static SNMPC (kappa {kappa:g}, n_u {n_u}), accurate, {track}", None,
                         _gain(runs, "asnmpc", "accurate", track, reference=name)))
    seeds = runs.groupby(["controller", "scenario", "track"])["seed"].nunique()
    single = sorted(set(seeds[seeds == 1].index.get_level_values("scenario"))) if seeds.max() > 1 else []
    once = f" (one for {', '.join(f'`{sc}`' for sc in single)}: without noise a run does not depend on its seed)" if single else ""
    lines = [
        "# Ablation report",
        "",
        f"{runs['seed'].nunique()} seed(s) per job{once}; gains are in the mean over seeds of the max lateral deviation, positive = smaller than the",
        "reference, with a paired bootstrap 95 % interval over seeds. Changes between scenarios are increases (%).",
        "",
        "The headline `inaccurate` scenario keeps the authors' fixed default sigma_w = [0.8, 0.35, 0.035] (v_lon, v_lat, psi_dot)",
        "against the re-drawn paper noise: it is what their SNMPC assumes when nothing tells it the noise, and the paper names no other",
        "values. `inaccurate-low` (half of each range's lower bound) and `inaccurate-high` (1.5 x each upper bound) bracket it.",
        "",
        "| claim | paper | ours |",
        "| --- | --- | --- |",
    ]
    for claim, paper, ours in rows:
        lines.append(f"| {claim} | {'' if paper is None else f'{paper} %'} | {_fmt(ours)} |")
    feas = summary[summary.scenario == "feasibility"]
    if len(feas):
        lines += ["", "## Feasibility study (larger noise): infeasible calls per run", "", "| controller | track | infeasible calls (mean) | laps completed |", "| --- | --- | --- | --- |"]
        for _, r in feas.iterrows():
            lines.append(f"| {r.controller} | {r.track} | {r.infeasible_calls:.1f} | {r.laps_completed}/{r.seeds} |")
    if pareto is not None:
        grid = pareto[pareto.kind == "static grid"]
        lines += ["", "## Tracking and constraints: against the static front (accurate, Monteblanco)", "",
                  f"Mean max |e_lat| and true-h violations per run with 95 % half-widths; the static grid has {int(grid.seeds.max())} seed(s) per",
                  "pair, the compared controllers their own. Below the front is better than every static pair it is compared with on",
                  "one axis and no worse on the other; above, some static pair is better on both. `plots/pareto.png` shows it.", "",
                  "| controller | violations per run | max abs e_lat (m) | position |", "| --- | --- | --- | --- |"]
        for _, r in pareto[pareto.kind != "static grid"].iterrows():
            lines.append(f"| {r.controller} | {r.constraint_violations:.1f} ± {np.nan_to_num(r.constraint_violations_ci95):.1f} | "
                         f"{r.max_abs_e_lat_m:.2f} ± {np.nan_to_num(r.max_abs_e_lat_m_ci95):.2f} | {r.position} |")
    for variant in VARIANTS:
        lines += _variant_section(runs, variant)
    if (folder / "recovery.csv").is_file():  # written with the study's tables (``evaluate.write_tables``)
        rec = pd.read_csv(folder / "recovery.csv")
        lines += ["", "## The online noise estimate: share of the inaccurate assumption's loss won back", "",
                  "100 % tracks as well as the accurate assumption (the simulated sigmas), 0 % as the inaccurate one; paired",
                  "bootstrap 95 % interval over seeds (`recovery.csv`). Target (estimator issue): >= 80 % for sSNMPC on Monteblanco.", "",
                  "| controller | scenario | track | seeds | loss of the inaccurate assumption (m) | won back | 95 % CI | "
                  "violations per run: inaccurate, estimated, accurate |",
                  "| --- | --- | --- | --- | --- | --- | --- | --- |"]
        for _, r in rec.iterrows():
            ci = "" if np.isnan(r.recovered_ci_lo) else f"[{r.recovered_ci_lo:.0f}, {r.recovered_ci_hi:.0f}] %"
            lines.append(f"| {r.controller} | {r.scenario} | {r.track} | {r.seeds} | {r.gap_m:.3f} | {r.recovered_pct:.0f} % | {ci} | "
                         f"{r.violations_inaccurate:.1f}, {r.violations_estimated:.1f}, {r.violations_accurate:.1f} |")
    stops = runs[runs.stop_reason != "duration"]
    if len(stops):
        lines += ["", "## Runs that stopped early", "", "| controller | scenario | track | seed | reason | at t [s] |", "| --- | --- | --- | --- | --- | --- |"]
        for _, r in stops.iterrows():
            lines.append(f"| {r.controller} | {r.scenario} | {r.track} | {r.seed} | {r.stop_reason} | {r.duration_s:.1f} |")
    lines += ["", "## Figures", ""]
    for png in sorted((folder / "plots").glob("*_boxplot.png")):
        lines.append(f"![{png.stem}](plots/{png.name})")
    path = folder / "report.md"
    from asnmpc.atomic import write_text_atomic

    write_text_atomic(path, "\n".join(lines) + "\n")
    return path
