"""``asnmpc ablate --study ceiling``: how much any schedule of kappa and n_u can gain on monteblanco. sSNMPC, every
static pair of the oracle's grid (the best of which is the tuned static SNMPC), the shipped ``both`` agent and the
oracle in both noise kinds and both objectives, under ``accurate`` and ``inaccurate``, paired by seed."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from asnmpc.analysis import plots
from asnmpc.analysis.tables import ORACLE_TABLE, summarize, with_interval
from asnmpc.atomic import write_atomic
from asnmpc.experiments.build import build_track
from asnmpc.experiments.config import compose_config
from asnmpc.experiments.controllers import ORACLE
from asnmpc.experiments.evaluate import evaluate, open_study, plan
from asnmpc.experiments.jobs import Job, static_name, validate
from asnmpc.experiments.static_grid import best_static, grid_table
from asnmpc.rl.oracle import NOISES, OBJECTIVES, OracleSettings

SCENARIOS = ["accurate", "inaccurate"]
TRACK = "monteblanco"
ORACLES = [f"{ORACLE}-{noise}-{objective}" for noise in NOISES for objective in OBJECTIVES]
COLUMNS = ["scenario", "controller", "role", "seeds", "max abs e_lat (m)", "gain over sSNMPC [%]", "gain over best static [%]",
           "violations/run", "violations difference", "infeasible calls/run", "verdict", "kappa picked", "n_u picked"]


def ceiling_controllers(oracle: OracleSettings, oracles: list[str] = ORACLES) -> list[str]:
    """sSNMPC, the shipped ``both``, each static pair of the oracle's grid, then the oracles."""
    return ["ssnmpc", "asnmpc", *[static_name(k, n) for k, n in oracle.grid], *oracles]


def _shares(choices: pd.DataFrame, column: str) -> str:
    """How often each value of ``column`` was chosen, e.g. ``0: 60 %, 0.4: 40 %``."""
    share = choices[column].value_counts(normalize=True).sort_index()
    return ", ".join(f"{v:g}: {p:.0%}" for v, p in share.items())


def ceiling_table(runs: pd.DataFrame, oracle: pd.DataFrame, grid: list[tuple[float, int]], oracles: list[str] = ORACLES) -> pd.DataFrame:
    """Per scenario: sSNMPC, the best static pair of ``grid``, ``both`` and the oracles, each with its mean max |e_lat|,
    the paired gains over sSNMPC and over the best static pair, violations and infeasible calls, the verdict against
    sSNMPC and, for an oracle, how often it picked each kappa and n_u (``oracle``: the study's oracle.csv.gz)."""
    rows = []
    statics = [static_name(k, n) for k, n in grid]
    for scenario in SCENARIOS:
        here = runs[(runs.scenario == scenario) & (runs.track == TRACK)]
        if not len(here):
            continue
        best = best_static(grid_table(here[here.controller.isin(statics)]))
        vs_default = summarize(here, "ssnmpc").set_index("controller")
        vs_best = summarize(here, best).set_index("controller")
        for name, role in [("ssnmpc", "static default"), (best, "best static pair"), ("asnmpc", "shipped both"),
                           *[(o, "oracle") for o in oracles]]:
            if name not in vs_default.index:
                continue
            r, b = vs_default.loc[name], vs_best.loc[name]
            chosen = oracle[(oracle.controller == name) & (oracle.scenario == scenario) & oracle.chosen] if len(oracle) else oracle
            rows.append({
                "scenario": scenario, "controller": name, "role": role, "seeds": int(r.seeds),
                "max abs e_lat (m)": f"{r.max_abs_e_lat_m:.3f} ± {r.max_abs_e_lat_m_ci95:.3f}",
                "gain over sSNMPC [%]": with_interval(r.improvement_max_e_lat_pct, r.improvement_ci_lo, r.improvement_ci_hi),
                "gain over best static [%]": with_interval(b.improvement_max_e_lat_pct, b.improvement_ci_lo, b.improvement_ci_hi),
                "violations/run": f"{r.constraint_violations:.1f}",
                "violations difference": with_interval(r.violations_diff, r.violations_diff_ci_lo, r.violations_diff_ci_hi),
                "infeasible calls/run": f"{r.infeasible_calls:.1f}", "verdict": r.verdict if isinstance(r.verdict, str) else "",
                "kappa picked": _shares(chosen, "kappa") if len(chosen) else "", "n_u picked": _shares(chosen, "n_u") if len(chosen) else "",
            })
    return pd.DataFrame(rows, columns=COLUMNS)


def draw_decisions(folder: Path, runs: pd.DataFrame, base: list[str], oracles: list[str] = ORACLES) -> list[Path]:
    """Per scenario, the kappa and T_u that the shipped ``both`` and each oracle applied along the lap at the lowest
    seed (as the paper's Fig. 1 shows the agent's), from the jobs' logs; a job whose log is not there is left out."""
    cfg, _ = compose_config([f"track.name={TRACK}", *base])
    track, out = build_track(cfg), []
    (folder / "plots").mkdir(exist_ok=True)
    for scenario in SCENARIOS:
        here = runs[(runs.scenario == scenario) & (runs.track == TRACK)]
        if not len(here):
            continue
        seed = int(here.seed.min())
        logs = {}
        for name in ("asnmpc", *oracles):
            log = folder / "jobs" / Job(name, scenario, TRACK, seed).key / "log.parquet"
            if log.is_file():
                logs[name] = pd.read_parquet(log, columns=["x_pos", "y_pos", "kappa", "n_u"])
        if logs:
            out.append(plots.parameters(logs, track, cfg.controller.mpc.Ts, folder / "plots" / f"{scenario}_{TRACK}_decisions.png"))
    return out


def _job_order(controller: str) -> tuple[int, int]:
    """Static controllers and the agent first, then the clairvoyant oracle, then the sampled one (four times as dear);
    within an oracle kind the e_lat objective (the paper's metric, and the imitating agents' teacher) before the reward."""
    if not controller.startswith(ORACLE):
        return 0, 0
    return 2 if "-sampled-" in controller else 1, 0 if controller.endswith("-e_lat") else 1


def run_ceiling(study: dict, base: list[str], seeds: int, quick: bool, resume, executor: str, workers: int | None,
                address: str | None) -> tuple[Path, pd.DataFrame, pd.DataFrame, Path]:
    """Validate, open (or resume) the folder, run the jobs, write ``ceiling.csv``. ``quick``: one seed and the
    clairvoyant oracle with the reward only. Returns (folder, runs, summary, ceiling.csv)."""
    cfg, _ = compose_config(base)
    oracles = [f"{ORACLE}-clairvoyant-reward"] if quick else ORACLES
    jobs = validate(plan(ceiling_controllers(cfg.oracle, oracles), SCENARIOS, [TRACK], 1 if quick else seeds, None), base)
    jobs.sort(key=lambda j: _job_order(j.controller))  # a stopped study has the cheap rows of both scenarios first
    folder = open_study("ablate", base, study, TRACK, resume)
    runs, summary = evaluate(jobs, base, folder, executor, workers, address)
    chosen = pd.read_csv(folder / ORACLE_TABLE) if (folder / ORACLE_TABLE).is_file() else pd.DataFrame()
    table = ceiling_table(runs, chosen, cfg.oracle.grid, oracles)
    write_atomic(folder / "ceiling.csv", lambda p: table.to_csv(p, index=False))
    draw_decisions(folder, runs, base, oracles)
    return folder, runs, summary, folder / "ceiling.csv"
