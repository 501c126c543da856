"""``asnmpc eval`` (and the engine of ``asnmpc ablate``): run jobs, assemble tables, draw the figures."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pandas as pd
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from asnmpc.atomic import remove_partials, write_atomic, write_text_atomic
from asnmpc.errors import Interrupted, UserError, WorkerLost, read_json
from asnmpc.analysis import plots
from asnmpc.experiments.build import build_track, runs_root
from asnmpc.experiments.config import compose_config, to_yaml
from asnmpc.experiments.executor import check_executor, run_all
from asnmpc.experiments.jobs import Job, is_oracle, run_job
from asnmpc.experiments.rundir import collect_meta, persistent_run_folder, write_provenance
from asnmpc.analysis.tables import ORACLE_TABLE, REFERENCE, collect_oracle, collect_runs, recovery, summarize
from asnmpc.vehicle.ggv import Ggv

PLAN = "plan.json"  # what a study runs (``open_study``)


def seed_range(seeds: int, first_seed: int = 0) -> list[int]:
    """The seeds ``first_seed`` .. ``first_seed + seeds - 1`` of ``--seeds`` and ``--first-seed``."""
    if seeds < 1:
        raise UserError(f"--seeds: expected at least 1, got {seeds}")
    if first_seed < 0:
        raise UserError(f"--first-seed: expected a seed >= 0, got {first_seed}")
    return list(range(first_seed, first_seed + seeds))


def plan(controllers: list[str], scenarios: list[str], tracks: list[str], seeds: int, policy: str | dict[str, str] | None,
         first_seed: int = 0) -> list[Job]:
    """The jobs, the ``seed_range`` innermost. ``policy`` replaces the shipped agent: one file for every agent
    controller (``asnmpc*``, not the oracle, which runs no policy), or a file per controller name (``policy_bindings``)."""
    seed_list = seed_range(seeds, first_seed)
    bound = policy if isinstance(policy, dict) else {c: policy for c in controllers if policy and is_agent(c)}
    return [Job(c, sc, tr, s, bound.get(c)) for tr in tracks for sc in scenarios for c in controllers for s in seed_list]


def is_agent(name: str) -> bool:
    """Whether controller ``name`` runs a policy: an ``asnmpc*`` controller other than the oracle."""
    return name.startswith("asnmpc") and not is_oracle(name)


def policy_bindings(entries: list[str], controllers: list[str]) -> str | dict[str, str] | None:
    """``--policy`` entries: one FILE for every ``asnmpc*`` controller, or CONTROLLER=FILE entries, each for one
    of ``controllers`` (so that a candidate policy is paired with a shipped agent in one study)."""
    if not entries:
        return None
    if len(entries) == 1 and entries[0].split("=", 1)[0] not in controllers:
        return entries[0]
    bound: dict[str, str] = {}
    for entry in entries:
        name, sep, path = entry.partition("=")
        if not sep or name not in controllers or not is_agent(name) or not path:
            raise UserError(f"--policy {entry}: expected CONTROLLER=FILE with an agent controller of --controller "
                            f"({', '.join(c for c in controllers if is_agent(c)) or 'none given'}), or one FILE for all")
        if name in bound:
            raise UserError(f"--policy {entry}: a second policy for {name}")
        bound[name] = path
    return bound


def _run(job: Job, base: list[str], folder: str) -> str:
    run_job(job, base, Path(folder))
    return job.key


def execute(jobs: list[Job], base: list[str], folder: Path, executor: str, workers: int | None, address: str | None, show: bool = True) -> None:
    """Run the jobs whose folder has no ``summary.json`` yet (an interrupted run resumes where it stopped).
    Stopped by Ctrl-C or SIGTERM, it raises ``Interrupted`` with the command that resumes the study around ``folder``."""
    pending = [j for j in jobs if not (folder / "jobs" / j.key / "summary.json").is_file()]
    args = [(j, base, str(folder / "jobs" / j.key)) for j in pending]
    cols = (TextColumn("jobs"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    with Progress(*cols, transient=True, disable=not show) as bar:
        task = bar.add_task("jobs", total=len(jobs), completed=len(jobs) - len(pending))
        try:
            for _ in run_all(_run, args, executor, workers, address):
                bar.advance(task)
        except (KeyboardInterrupt, WorkerLost) as e:
            done = sum((folder / "jobs" / j.key / "summary.json").is_file() for j in jobs)
            study = next((p for p in (folder, *folder.parents) if (p / PLAN).is_file()), None)
            if study is None:  # jobs run outside a study: nothing to resume
                raise
            command = read_json(study / PLAN, "command")["command"]
            rest = (f"{done} of {len(jobs)} jobs finished in {folder}: run the rest with asnmpc {command} --resume {study} "
                    f"and the options it was started with")
            if isinstance(e, WorkerLost):
                raise WorkerLost(f"{e}; {rest}") from None
            raise Interrupted(f"stopped with {rest}") from None
        finally:  # the workers have stopped: what a killed one was writing goes
            for j in pending:
                remove_partials(folder / "jobs" / j.key)


def write_tables(folder: Path, reference: str = REFERENCE) -> tuple[pd.DataFrame, pd.DataFrame]:
    """``runs.csv``, ``summary.csv`` (gains paired against ``reference``), with an ``-est`` controller ``recovery.csv``, and
    with an oracle ``oracle.csv.gz`` (every oracle job's candidates and choices)."""
    runs = collect_runs(folder / "jobs")
    summary = summarize(runs, reference)
    write_atomic(folder / "runs.csv", lambda p: runs.to_csv(p, index=False))
    write_atomic(folder / "summary.csv", lambda p: summary.to_csv(p, index=False))
    rec = recovery(runs)
    if len(rec):
        write_atomic(folder / "recovery.csv", lambda p: rec.to_csv(p, index=False))
    oracle = collect_oracle(folder / "jobs")
    if len(oracle):
        write_atomic(folder / ORACLE_TABLE, lambda p: oracle.to_csv(p, index=False, compression="gzip"))
    return runs, summary


PANEL_LIMIT = 8  # controllers per figure


def draw(folder: Path, runs: pd.DataFrame, base: list[str]) -> list[Path]:
    """The figures per (scenario, track) from each controller's first seed (the map of kappa and T_u where
    they change); box plots over all seeds.

    A group of more than ``PANEL_LIMIT`` controllers (the static grid) gets none: one panel or line per
    controller would not be readable; the grid has its own map (``plots.static_grid``).
    """
    out = []
    (folder / "plots").mkdir(exist_ok=True)
    for (sc, tr), g in runs.groupby(["scenario", "track"]):
        if g["controller"].nunique() > PANEL_LIMIT:
            continue
        seed = int(g["seed"].min())
        logs = {c: pd.read_parquet(folder / "jobs" / Job(c, sc, tr, seed).key / "log.parquet") for c in sorted(set(g["controller"]))}
        cfg, _ = compose_config([f"track.name={tr}", *base])
        track = build_track(cfg)
        stem = folder / "plots" / f"{sc}_{tr}"
        out += [
            plots.deviations(logs, Path(f"{stem}_deviations.png")),
            plots.gg_diagram(logs, Ggv(cfg.vehicle.ggv), Path(f"{stem}_gg.png")),
            plots.heatmap(logs, track, Path(f"{stem}_heatmap.png")),
            plots.status(logs, Path(f"{stem}_status.png")),
        ]
        if any(log[c].nunique() > 1 for log in logs.values() for c in ("kappa", "n_u") if c in log):  # an agent adapts them
            out.append(plots.parameters(logs, track, cfg.controller.mpc.Ts, Path(f"{stem}_kappa_tu.png")))
        all_logs = {c: pd.concat([pd.read_parquet(folder / "jobs" / Job(c, sc, tr, int(s)).key / "log.parquet") for s in gc["seed"]])
                    for c, gc in g.groupby("controller")}
        out.append(plots.boxplots({f"{sc} / {tr}": all_logs}, Path(f"{stem}_boxplot.png")))
    return out


def open_study(command: str, base: list[str], spec: dict, label: str, resume: Path | None) -> Path:
    """The folder of a study: a new ``runs/<command>/<stamp>_<label>/`` with its provenance and ``plan.json``
    (``spec``: what the study runs, and ``base``), or ``resume``, which must be a folder of the same
    command whose plan is this one. Bad input writes nothing."""
    check_executor(spec.get("executor", "local"))
    # Where outputs go (paths.*) and how jobs run (executor) do not change a result; the rest must match.
    results_base = [o for o in base if not o.lstrip("+~").startswith("paths.")]
    plan_doc = {"command": command, "base": results_base, **{k: v for k, v in spec.items() if k != "executor"}}
    if resume is not None:
        resume = Path(resume)
        if not (resume / PLAN).is_file():
            what = "does not exist" if not resume.exists() else f"has no {PLAN}"
            raise UserError(f"--resume {resume}: {what} (expected a folder that asnmpc {command} created)")
        stored = read_json(resume / PLAN, "command")
        if stored.get("command") != command:
            raise UserError(f"--resume {resume}: a folder of asnmpc {stored.get('command')}, not of asnmpc {command}")
        diff = sorted(k for k in set(stored) | set(plan_doc) if stored.get(k) != plan_doc.get(k))
        if diff:
            raise UserError(f"--resume {resume}: it holds another study (differs in {', '.join(diff)}); resume it with the options it was started with")
        return resume
    cfg, node = compose_config(base)
    folder = persistent_run_folder(runs_root(cfg), command, label, cfg.tag)
    write_provenance(folder, to_yaml(node), base, collect_meta({"seeds": spec.get("seeds", [])}, sys.argv))
    write_text_atomic(folder / PLAN, json.dumps(plan_doc, indent=2))
    return folder


def study_label(jobs: list[Job]) -> str:
    """The track of the jobs, or ``tracks`` for several."""
    return Path(jobs[0].track).stem if len({j.track for j in jobs}) == 1 else "tracks"


def evaluate(jobs: list[Job], base: list[str], folder: Path, executor: str, workers: int | None, address: str | None,
             show: bool = True, reference: str = REFERENCE) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Run the jobs not yet finished in ``folder``, then write its tables (gains over ``reference``) and plots."""
    folder.mkdir(parents=True, exist_ok=True)
    execute(jobs, base, folder, executor, workers, address, show)
    runs, summary = write_tables(folder, reference)
    draw(folder, runs, base)
    return runs, summary
