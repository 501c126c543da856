"""The ``asnmpc`` command line: Typer commands that compose Hydra configs and run experiments."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Optional

import typer
from rich.console import Console
from rich.table import Table

from asnmpc.errors import FULL, Interrupted, UserError, check_choice, disk_full
from asnmpc.experiments.controllers import ABLATION_DEFAULTS, CONTROLLERS, ORACLE_PATTERN, SCHEDULED_PATTERN, STATIC_PATTERN
from asnmpc.signals import interrupt_on_sigterm
from asnmpc.threads import pin_blas_env

app = typer.Typer(add_completion=False, no_args_is_help=True, help="Adaptive stochastic NMPC experiment runner.")
tracks_app = typer.Typer(no_args_is_help=True, help="List, show, plot, import and generate tracks.")
app.add_typer(tracks_app, name="tracks")
agents_app = typer.Typer(no_args_is_help=True, help="Ship trained agents into asnmpc/agents/ and show how a training stands.")
app.add_typer(agents_app, name="agents")
# Tables are wide: outside a terminal (pipes, CI logs) do not fold them to 80 columns.
console = Console(width=None if sys.stdout.isatty() else 200, soft_wrap=True)  # a message line is never broken: its command stays copyable
err_console = Console(stderr=True)

OverridesArg = typer.Argument(None, help="Hydra overrides, key=value (e.g. sim.duration_s=30 disturbance=paper).")


def _compose(options: dict[str, Optional[str]], overrides: Optional[list[str]]):
    """Map Typer options to Hydra overrides: ``--track X`` is ``track=X`` for a built-in track and
    ``track.name=X`` for an imported one or a file; other options always select a group option."""
    from asnmpc.experiments.config import compose_config
    from asnmpc.paths import CONF_DIR

    ov: list[str] = []
    for group, value in options.items():
        if value is None:
            continue
        if group != "track" or (CONF_DIR / group / f"{value}.yaml").is_file():
            ov.append(f"{group}={value}")
        else:
            ov.append(f"{group}.name={value}")
    ov += list(overrides or [])
    cfg, node = compose_config(ov)
    return cfg, node, ov


def _table(title: str, rows: list[dict]) -> Table:
    table = Table(title=title)
    if rows:
        for col in rows[0]:
            table.add_column(str(col))
        for r in rows:
            table.add_row(*[f"{v:.4g}" if isinstance(v, float) else str(v) for v in r.values()])
    return table


@tracks_app.command("list")
def tracks_list(overrides: Optional[list[str]] = OverridesArg) -> None:
    """Built-in and imported tracks with length, top speed and lap time."""
    from asnmpc.experiments.build import planning_ggv, track_library

    cfg, _, _ = _compose({}, overrides)
    lib = track_library(cfg)
    rows = []
    for name, path in lib.names().items():
        f = lib.load(name, planning_ggv(cfg)).figures()
        kind = "built-in" if path.parent == lib.builtin_dir else "imported"
        rows.append({"name": name, "kind": kind, "length_m": f["length_m"], "v_max_mps": f["v_max_mps"], "lap_time_s": f["lap_time_s"]})
    console.print(_table("tracks", rows))


@tracks_app.command("show")
def tracks_show(name: str, overrides: Optional[list[str]] = OverridesArg) -> None:
    """Figures of one track."""
    from asnmpc.experiments.build import planning_ggv, track_library

    cfg, _, _ = _compose({}, overrides)
    track = track_library(cfg).load(name, planning_ggv(cfg), cfg.track.v_top_mps)
    console.print(_table(name, [{"figure": k, "value": v} for k, v in track.figures().items()]))
    if track.description:
        console.print(track.description)


@tracks_app.command("plot")
def tracks_plot(name: str, out: Optional[Path] = typer.Option(None, help="PNG file (default: NAME.png here)."), overrides: Optional[list[str]] = OverridesArg) -> None:
    """Write a PNG of the borders with the race line coloured by speed."""
    from asnmpc.experiments.build import planning_ggv, track_library
    from asnmpc.analysis.track_plot import plot_track

    cfg, _, _ = _compose({}, overrides)
    track = track_library(cfg).load(name, planning_ggv(cfg), cfg.track.v_top_mps)
    path = out or Path(f"{track.name}.png")
    plot_track(track, path)
    console.print(f"wrote {path}")


@tracks_app.command("import")
def tracks_import(
    file: Path = typer.Argument(..., help="TUM-CONTROL track_*.json or TUMFTM racetrack-database .csv"),
    name: str = typer.Option(..., "--name", help="Name to store the track under."),
    raceline: Optional[Path] = typer.Option(None, help="TUM-CONTROL reftraj_*.json with the race line and speed."),
    overwrite: bool = typer.Option(False, help="Replace an imported track (or the --out file) of the same name."),
    out: Optional[Path] = typer.Option(None, help="Write the project-format file here instead of the user track folder."),
    description: Optional[str] = typer.Option(None, help="The file's description (default: the source files' names)."),
    overrides: Optional[list[str]] = OverridesArg,
) -> None:
    """Convert external track data into the project format in the user track folder (or --out)."""
    from asnmpc.experiments.build import planning_ggv, track_library

    cfg, _, _ = _compose({}, overrides)
    lib = track_library(cfg)
    dest = lib.import_file(file, name, planning_ggv(cfg), raceline, overwrite, out, description)
    f = lib.load(str(dest) if out is not None else name, planning_ggv(cfg)).figures()
    console.print(f"imported '{name}' to {dest}: {f['length_m']} m, v_max {f['v_max_mps']} m/s, lap {f['lap_time_s']} s")


@tracks_app.command("generate")
def tracks_generate(
    name: str = typer.Option(..., "--name", help="Name to store the layout under."),
    seed: int = typer.Option(0, help="Seed of the random layout."),
    overwrite: bool = typer.Option(False, help="Replace a track of the same name."),
    overrides: Optional[list[str]] = OverridesArg,
) -> None:
    """Draw a random closed layout within the built-in tracks' ranges into the user track folder."""
    from asnmpc.experiments.build import planning_ggv, track_library

    cfg, _, _ = _compose({}, overrides)
    lib = track_library(cfg)
    dest = lib.generate(name, seed, planning_ggv(cfg), overwrite)
    f = lib.load(name, planning_ggv(cfg)).figures()
    console.print(f"generated '{name}' (seed {seed}) at {dest}: {f['length_m']} m, v_max {f['v_max_mps']} m/s, lap {f['lap_time_s']} s")


@agents_app.command("ship")
def agents_ship(
    run: Path = typer.Argument(..., help="A training run folder (runs/train/<folder>)."),
    name: str = typer.Option(..., "--name", help="The agent's name: both, kappa, uph, or a new one."),
    final: bool = typer.Option(False, "--final", help="Ship the run's final policy instead of its selected one (best.zip)."),
    step: Optional[int] = typer.Option(None, "--step", help="Ship the kept policy evaluated/STEP.zip instead (a PPO run's step, "
                                       "a DAgger run's number of labels), e.g. the one agents select ranks first."),
) -> None:
    """Copy a training run's selected policy (best.zip), its resumable checkpoint and record into asnmpc/agents/NAME/."""
    from asnmpc.experiments.agents import ship

    dest = ship(run, name, final=final, step=step)
    console.print(f"shipped {run} as '{name}': {dest} (continue it with: asnmpc train --resume {dest})")


@agents_app.command("status")
def agents_status(
    folder: Path = typer.Argument(..., help="A training run folder (runs/train/<folder>) or a shipped agent (asnmpc/agents/<name>)."),
    min_steps: int = typer.Option(100_000, help="The stopping rule's least number of steps."),
    window: float = typer.Option(0.25, help="The stopping rule's window: the share of the last steps in which no evaluation beat the best."),
) -> None:
    """How a training stands: its checkpoint, its best evaluation, and whether it has plateaued (the agents issue's rule)."""
    from asnmpc.experiments.agents import check_window, dagger_status, plateau_verdict, training_status

    check_window(window)  # also for a DAgger run, which has no stopping rule to apply it to
    if (record := dagger_status(folder)) is not None:
        console.print(_table(f"training: {folder}", [{"item": k, "value": v} for k, v in record.items()]))
        return
    p, record = training_status(folder, min_steps, window)
    console.print(_table(f"training: {folder}", [{"item": k, "value": v} for k, v in record.items()]))
    console.print(plateau_verdict(folder, p, window))


@agents_app.command("select")
def agents_select(
    run: Path = typer.Argument(..., help="A training run folder trained with ppo.keep_evaluated=true."),
    scenario: list[str] = typer.Option(["inaccurate", "inaccurate-low", "inaccurate-high"], help="Scenarios to judge on (repeatable)."),
    seeds: int = typer.Option(10, help="Seeds per scenario and candidate."),
    first_seed: int = typer.Option(100, "--first-seed", help="The first seed: away from the seeds a policy is finally judged on (0-19)."),
    from_step: int = typer.Option(0, "--from-step", help="Judge the policies kept from this step on."),
    track: Optional[str] = typer.Option(None, help="Track (default: the training's)."),
    executor: str = typer.Option("local", help="local (process pool), ray, slurm."),
    workers: Optional[int] = typer.Option(None, help="Local workers (default: the number of cores)."),
    address: Optional[str] = typer.Option(None, help="Ray cluster address (default: start a local Ray)."),
    resume: Optional[Path] = typer.Option(None, help="Finish an interrupted select folder; the same options."),
    reference: Optional[str] = typer.Option(None, help="The controller each policy is paired against, one of eval's "
                                            "(default: asnmpc, the shipped both agent), e.g. ssnmpc-k0-n5 for a static pair."),
    overrides: Optional[list[str]] = OverridesArg,
) -> None:
    """Judge a training's kept policies on more seeds, each paired against a reference (default: the shipped both
    agent): select.csv, best first."""
    from asnmpc.analysis.tables import with_interval
    from asnmpc.experiments.select import CANDIDATE, REFERENCE_CONTROLLER, select

    reference = reference or REFERENCE_CONTROLLER
    folder, summary, ranked = select(run, list(scenario), seeds, first_seed, from_step, track, list(overrides or []),
                                     executor, workers, address, resume, reference=reference)
    shown = [{"candidate": r.controller, "scenario": r.scenario, "max |e_lat| [m]": f"{r.max_abs_e_lat_m:.3f}",
              "violations": r.constraint_violations,
              "gain [%]": with_interval(r.improvement_max_e_lat_pct, r.improvement_ci_lo, r.improvement_ci_hi),
              "violations difference": with_interval(r.violations_diff, r.violations_diff_ci_lo, r.violations_diff_ci_hi),
              "verdict": r.verdict, "return difference": with_interval(r.return_diff, r.return_diff_ci_lo, r.return_diff_ci_hi, spec="+.2f")}
             for r in summary.itertuples()]
    console.print(_table(f"agents select: each kept policy paired by seed against {reference} over seeds "
                         f"{first_seed}-{first_seed + seeds - 1}, with 95 % intervals", shown))
    best = ranked.iloc[0]
    console.print(f"best by the mean return difference over the scenarios: {CANDIDATE}{int(best.step)} ({best.mean_return_diff:+.2f}), "
                  f"{best.policy}; judge it on seeds 0-19 with asnmpc eval --policy asnmpc-robust=<file>, "
                  f"ship it with asnmpc agents ship {run} --name <name> --step {int(best.step)}")
    console.print(f"run folder: {folder}")


@app.command()
def hotspots(
    folder: Path = typer.Argument(..., help="A folder of asnmpc eval, ablate or agents select."),
    bin_m: float = typer.Option(20.0, "--bin-m", help="Bin length along the track (m)."),
    share: float = typer.Option(0.9, help="The share of the violation steps the hotspot bins hold (fewest bins first)."),
    after_m: float = typer.Option(60.0, "--after-m", help="A run's max |e_lat| up to this far after a hotspot counts as near it (m)."),
    reference: Optional[str] = typer.Option(None, help="The controller whose violations define the hotspots (default: all controllers together)."),
) -> None:
    """Where along the track the violations and each run's max |e_lat| lie: hotspots.csv, hotspot_bins.csv and plots."""
    from asnmpc.analysis.hotspots import write

    cover, figures = write(folder, bin_m, share, after_m, reference)
    if cover.empty:
        console.print(f"no true-h violations in {folder}: no hotspots")
    shown = [{"scenario": r.scenario, "track": r.track, "controller": r.controller, "hotspots [m]": r.segments,
              "share of violation steps": f"{100 * r.violation_share:.0f} %", f"runs with max |e_lat| in or {after_m:g} m after": f"{r.runs_max_near} / {r.runs}",
              "runs with max |e_lat| in a violated interval": f"{r.runs_max_in_violated_interval} / {r.runs}"}
             for r in cover.itertuples()]
    console.print(_table(f"hotspots: the fewest {bin_m:g} m bins holding {100 * share:g} % of the violation steps of "
                         f"{reference or 'all controllers'}, per scenario and track (per segment: hotspots.csv)", shown))
    console.print(f"written: {folder / 'hotspots.csv'}, {folder / 'hotspot_bins.csv'} and {len(figures)} figures in {folder / 'plots'}")


@app.command()
def front(folder: Path = typer.Argument(..., help="A folder of asnmpc eval, ablate or agents select with static SNMPCs ssnmpc-k<kappa>-n<n_u>.")) -> None:
    """Each controller against the static front of the folder's ssnmpc-k<kappa>-n<n_u>, per scenario and track: front.csv and plots."""
    from asnmpc.experiments.front import write

    table, figures = write(folder)
    shown = [{"scenario": r.scenario, "track": r.track, "controller": r.controller, "seeds": r.seeds,
              "violations per run": f"{r.constraint_violations:.1f} ± {r.constraint_violations_ci95:.1f}",
              "max |e_lat| [m]": f"{r.max_abs_e_lat_m:.3f} ± {r.max_abs_e_lat_m_ci95:.3f}", "position": r.position,
              "static pairs better (paired)": r.beaten_by or "none", "static pairs it beats (paired)": r.beats or "none"}
             for r in table[table.kind == "compared"].itertuples()]
    fronts = table[(table.kind == "static grid") & (table.position == "on")]
    console.print(_table("the controllers against the static front (the means' position; the paired verdicts over seeds)", shown))
    for (sc, tr), f in fronts.groupby(["scenario", "track"], sort=True):
        console.print(f"static front, {sc} on {tr}: " + ", ".join(f.sort_values("constraint_violations").controller))
    console.print(f"written: {folder / 'front.csv'} and {len(figures)} figures in {folder / 'plots'}")


@app.command()
def simulate(
    track: Optional[str] = typer.Option(None, help="Track name or file (default: monteblanco)."),
    controller: Optional[str] = typer.Option(None, help="Controller (default: baseline)."),
    disturbance: Optional[str] = typer.Option(None, help="Disturbance preset: none, paper, feasibility, quality."),
    scenario: Optional[str] = typer.Option(None, help="A scenario (noise and SNMPC assumption): nominal, accurate, inaccurate, ..."),
    seed: Optional[int] = typer.Option(None, help="Noise seed."),
    overrides: Optional[list[str]] = OverridesArg,
) -> None:
    """One closed-loop run; writes a run folder with the log and summary."""
    from asnmpc.experiments.config import check_effective
    from asnmpc.experiments.simulate import simulate as run

    extra = [f"seed={seed}"] if seed is not None else []
    cfg, node, ov = _compose({"track": track, "controller": controller, "disturbance": disturbance, "scenario": scenario}, [*extra, *(overrides or [])])
    check_effective(cfg, list(overrides or []), "simulate")
    folder, summary = run(cfg, node, ov)
    console.print(_table(f"simulate: {cfg.controller.name} on {cfg.track.name}", [{"metric": k, "value": v} for k, v in summary.items()]))
    console.print(f"run folder: {folder}")


@app.command("eval")
def eval_(
    track: list[str] = typer.Option(["modena"], help="Track(s); repeat the option for several."),
    scenario: list[str] = typer.Option(["accurate"], help="nominal, accurate, inaccurate, inaccurate-low, inaccurate-high, feasibility (repeatable)."),
    controller: list[str] = typer.Option(["ssnmpc", "asnmpc"], help=f"{', '.join(CONTROLLERS)}, {STATIC_PATTERN}, {ORACLE_PATTERN}, or {SCHEDULED_PATTERN} (repeatable)."),
    seeds: int = typer.Option(5, help="Seeds per job; every controller faces the same noise for a seed."),
    first_seed: int = typer.Option(0, "--first-seed", help="The first seed: --seeds 10 --first-seed 10 runs seeds 10-19 (fresh seeds to confirm a finding)."),
    policy: Optional[list[str]] = typer.Option(None, help="Policy file for the asnmpc controllers (default: the shipped agents), "
                                               "or CONTROLLER=FILE for one of them (repeatable), e.g. asnmpc-robust=runs/train/<folder>/best.zip."),
    executor: str = typer.Option("local", help="local (process pool), ray, slurm."),
    workers: Optional[int] = typer.Option(None, help="Local workers (default: the number of cores)."),
    address: Optional[str] = typer.Option(None, help="Ray cluster address (default: start a local Ray)."),
    resume: Optional[Path] = typer.Option(None, help="Finish an interrupted eval folder (skips finished jobs); the same options."),
    reference: Optional[str] = typer.Option(None, help="The controller the gains and violation differences are paired against (one of --controller; default: ssnmpc)."),
    overrides: Optional[list[str]] = OverridesArg,
) -> None:
    """Compare controllers over seeds: runs.csv, summary.csv (gain over ssnmpc or --reference), plots."""
    from asnmpc.analysis.tables import REFERENCE, with_interval
    from asnmpc.experiments.evaluate import evaluate, open_study, plan, policy_bindings, seed_range, study_label
    from asnmpc.experiments.jobs import validate

    base = list(overrides or [])
    if reference is not None and reference not in controller:
        raise UserError(f"--reference {reference}: expected one of the controllers evaluated ({', '.join(controller)})")
    reference = reference or REFERENCE
    policies = policy_bindings(list(policy or []), list(controller))
    jobs = plan(controller, scenario, track, seeds, policies, first_seed)
    spec = {"controllers": list(controller), "scenarios": list(scenario), "tracks": list(track),
            "seeds": seed_range(seeds, first_seed),
            "policy": policies, "executor": executor}
    resumed = open_study("eval", base, spec, study_label(jobs), resume) if resume is not None else None  # checks only
    planned, jobs = len(jobs), validate(jobs, base)
    if len(jobs) < planned:
        console.print(f"without noise a run does not depend on its seed: {planned - len(jobs)} of {planned} jobs left out "
                      "(each noise-free group runs its lowest seed)")
    folder = resumed or open_study("eval", base, spec, study_label(jobs), None)
    runs, summary = evaluate(jobs, base, folder, executor, workers, address, reference=reference)
    half = lambda ci: "" if ci != ci else f" ± {ci:.3f}"  # noqa: E731  (no half-width for one seed)
    shown = [{"controller": r.controller, "scenario": r.scenario, "track": r.track, "seeds": r.seeds,
              "max |e_lat| [m]": f"{r.max_abs_e_lat_m:.3f}{half(r.max_abs_e_lat_m_ci95)}", "violations": r.constraint_violations,
              "infeasible calls": r.infeasible_calls, "laps": r.laps_completed, "early stops": r.early_stops,
              f"gain over {reference} [%]": with_interval(r.improvement_max_e_lat_pct, r.improvement_ci_lo, r.improvement_ci_hi),
              "violations difference": with_interval(r.violations_diff, r.violations_diff_ci_lo, r.violations_diff_ci_hi),
              "verdict": r.verdict,
              "return difference": with_interval(r.return_diff, r.return_diff_ci_lo, r.return_diff_ci_hi, spec="+.1f")}
             for r in summary.itertuples()]
    console.print(_table(f"eval: mean over seeds (± 95 % half-width); paired by seed against {reference}: the gain in max |e_lat| "
                         "and the difference in true-h violations per run, with their 95 % intervals, the verdict on both, and the "
                         "difference in the episode return (the paper's reward, Eq. 6, summed over the run)", shown))
    if (folder / "recovery.csv").is_file():
        import pandas as pd

        console.print(_table("online noise estimate: share of the inaccurate assumption's loss won back [%] (recovery.csv)",
                             pd.read_csv(folder / "recovery.csv").to_dict("records")))
    console.print(f"run folder: {folder}")


@app.command()
def ablate(
    seeds: int = typer.Option(5, help="Seeds per job."),
    quick: bool = typer.Option(False, help="Check the pipeline: 20 s runs, 1 seed, monteblanco and modena, nominal and accurate."),
    controller: Optional[list[str]] = typer.Option(None, help=f"Override the controllers (default: {', '.join(ABLATION_DEFAULTS)})."),
    executor: str = typer.Option("local", help="local (process pool), ray, slurm."),
    workers: Optional[int] = typer.Option(None, help="Local workers (default: the number of cores)."),
    address: Optional[str] = typer.Option(None, help="Ray cluster address."),
    resume: Optional[Path] = typer.Option(None, help="Finish an interrupted ablate folder (skips finished jobs, grid included); the same options."),
    study: str = typer.Option("paper", help="paper; static-grid: first find the best static (kappa, n_u) on monteblanco; ceiling: the "
                              "oracle's gain against sSNMPC, the best static pair of its grid and both (monteblanco, accurate and inaccurate)."),
    grid_seeds: Optional[int] = typer.Option(None, help="Seeds per pair of the static grid (default: --seeds)."),
    overrides: Optional[list[str]] = OverridesArg,
) -> None:
    """The paper's study: controllers x {nominal, accurate, inaccurate} x {monteblanco, modena, lvms} x seeds,
    plus the feasibility, inaccurate-low and inaccurate-high scenarios on monteblanco; tables, plots and
    report.md beside the paper's numbers."""
    from asnmpc.experiments.ablate import AblationSpec, run_ablation

    if seeds < 1:
        raise UserError(f"--seeds: expected at least 1, got {seeds}")
    spec = AblationSpec(study, tuple(controller or ABLATION_DEFAULTS), seeds, seeds if grid_seeds is None else grid_seeds, quick)
    base = (["sim.duration_s=20"] if quick else []) + list(overrides or [])
    folder, runs, summary, report = run_ablation(
        spec, base, resume, executor, workers, address,
        on_grid=lambda name, grid: console.print(f"best static pair on monteblanco (accurate): {name} (grid in {grid})"))
    if study == "ceiling":
        import pandas as pd

        console.print(_table("the ceiling of adaptation: paired by seed against sSNMPC and the best static pair of the oracle's grid",
                             pd.read_csv(report, keep_default_na=False).to_dict("records")))
        console.print(f"table: {report}")
        return
    cols = ["controller", "scenario", "track", "seeds", "max_abs_e_lat_m", "infeasible_calls", "laps_completed", "early_stops", "improvement_max_e_lat_pct"]
    console.print(_table("ablate: mean over seeds; improvement in max |e_lat| over ssnmpc [%]", summary[cols].to_dict("records")))
    console.print(f"report: {report}")


@app.command()
def train(
    adapt: Optional[str] = typer.Option(None, help="What the agent adapts: both, kappa, uph."),
    algo: Optional[str] = typer.Option(None, help="How it learns: ppo (default) or dagger (imitating the oracle, both only; algo.* "
                                       "sets its rounds, oracle.* the teacher)."),
    track: Optional[str] = typer.Option(None, help="Training track (default: monteblanco)."),
    steps: Optional[int] = typer.Option(None, help="Total environment steps (ppo.total_steps)."),
    n_envs: Optional[int] = typer.Option(None, help="Parallel environments, one solver thread each "
                                         "(default: one per core, with --executor ray one per CPU of the cluster; a resumed run keeps its own unless given)."),
    seed: Optional[int] = typer.Option(None, help="Training seed."),
    resume: Optional[Path] = typer.Option(None, help="Continue this training run folder from its last checkpoint."),
    from_: str = typer.Option("last", "--from", help="With --resume: the checkpoint to continue from, last (checkpoints/last.zip) or "
                              "previous (the one saved before it, for a damaged last.zip)."),
    executor: str = typer.Option("local", help="Where the environment workers run: local (forked processes) or ray (Ray actors)."),
    address: Optional[str] = typer.Option(None, help="Ray cluster address with --executor ray (default: start a local Ray)."),
    overrides: Optional[list[str]] = OverridesArg,
) -> None:
    """Train the look-ahead PPO agent that adapts kappa and T_u (default: SNMPC, paper noise, monteblanco)."""
    from asnmpc.experiments.config import check_effective
    from asnmpc.experiments.env_factory import rl_overrides
    from asnmpc.experiments.train import run_training
    from asnmpc.rl.checkpoint import CHECKPOINTS

    check_choice("--from", from_, CHECKPOINTS)
    if from_ != "last" and resume is None:
        raise UserError(f"--from {from_}: expected with --resume RUN (the run folder whose checkpoint to continue from)")
    extra = [f"seed={seed}"] if seed is not None else []
    extra += [f"ppo.total_steps={steps}"] if steps is not None else []
    cfg, node, ov = _compose({"track": track, "adapt": adapt, "algo": algo}, rl_overrides([*extra, *(overrides or [])]))
    check_effective(cfg, list(overrides or []), "train")
    folder = run_training(cfg, node, ov, n_envs, resume, total_steps=steps, say=console.print, executor=executor, address=address,
                          resume_from=from_)
    from asnmpc.experiments.agents import plateau_verdict, policy_files, training_status
    from asnmpc.rl.records import DATASET, FITS

    if cfg.algo.name == "dagger" or (resume is not None and (folder / FITS).is_file()):
        import pandas as pd

        console.print(_table("DAgger: one row per fit", pd.read_csv(folder / FITS).to_dict("records")))
        console.print(f"policy: {folder / 'policy.zip'}; data set: {folder / DATASET}; run folder: {folder}")
        return
    best, final = policy_files(folder)
    console.print(f"policy: {folder / final} (best: {folder / best}); run folder: {folder}")
    if (folder / "eval.csv").is_file():
        console.print(plateau_verdict(folder, training_status(folder)[0]))


@app.command()
def bench(
    calls: int = typer.Option(1000, help="Timed controller calls per row (after the warm-up)."),
    warmup: int = typer.Option(100, help="Calls before timing starts."),
    out: Optional[Path] = typer.Option(None, help="Also write the table to this CSV file."),
    rl: bool = typer.Option(False, "--rl", help="Instead: RL environment steps/s and MPC calls/s with 1 and 2 workers."),
    rl_steps: int = typer.Option(160, help="Environment steps per row with --rl (40 swung by 0.9-1.2x between runs here)."),
    executor: str = typer.Option("local", help="With --rl: also time the workers on ray (Ray actors), beside the local ones."),
    address: Optional[str] = typer.Option(None, help="Ray cluster address with --executor ray (default: start a local Ray)."),
    quality: bool = typer.Option(False, "--quality", help="Instead: the SNMPC's tracking on the real Monteblanco line against the targets."),
    train: bool = typer.Option(False, "--train", help="Instead: where a short training's time goes, by part (s per 1,000 steps), and its steps/h."),
    rollouts: int = typer.Option(4, help="With --train: PPO rollouts (ppo.n_steps x --n-envs steps each)."),
    n_envs: int = typer.Option(2, "--n-envs", help="With --train: environment workers."),
    oracle: bool = typer.Option(False, "--oracle", help="Instead: the asnmpc-oracle's seconds per interval and per candidate (oracle.* sets its grid)."),
    intervals: int = typer.Option(3, help="With --oracle: intervals timed from the start, per noise kind."),
    estimator: bool = typer.Option(False, "--estimator", help="Instead: how fast and well the online noise estimate follows the re-draws."),
    seeds: int = typer.Option(10, help="With --estimator: seeds (110 s runs) per loop preset."),
    workers: Optional[int] = typer.Option(None, help="With --estimator: local workers (default: the number of cores)."),
    overrides: Optional[list[str]] = OverridesArg,
) -> None:
    """Time the NMPC and the SNMPC (n_u = 5, 25, 38 nodes) in closed loop on monteblanco under the paper noise,
    with --rl the RL environment's throughput, with --quality the closed-loop quality on a real line, or with
    --estimator the online noise estimate against the true sigmas."""
    import sys as _sys

    from rich.progress import Progress

    from asnmpc.atomic import write_atomic
    from asnmpc.experiments.bench import default_rows, rl_plan, run_bench, run_rl_bench
    from asnmpc.experiments.build import runs_root
    from asnmpc.experiments.config import override_keys, to_yaml
    from asnmpc.experiments.rundir import collect_meta, run_folder, wheel_platform, write_provenance
    from asnmpc.rl.ppo import check_train_executor

    if calls < 1 or warmup < 0:
        raise UserError("--calls must be >= 1 and --warmup >= 0")
    if quality:
        _bench_quality(out, overrides or [])
        return
    if train:
        _bench_train(rollouts, n_envs, out, overrides or [])
        return
    if oracle:
        _bench_oracle(intervals, out, overrides or [])
        return
    if estimator:
        _bench_estimator(seeds, workers, out, overrides or [])
        return
    check_train_executor(executor)
    if executor != "local" and not rl:
        raise UserError(f"--executor {executor}: only the --rl rows run on an executor")
    fixed = override_keys(list(overrides or [])) & {"controller.mpc.kappa", "controller.mpc.n_u", "controller.name"}
    if fixed and not rl:
        raise UserError(f"{sorted(fixed)[0]}: cannot take effect on bench: its rows fix the controller, n_u and kappa")
    cfg, node, ov = _compose({}, ["track=monteblanco", "disturbance=paper", "controller=snmpc", *(overrides or [])])
    with run_folder(runs_root(cfg), "bench", cfg.track.name, cfg.tag) as rf:
        write_provenance(rf.path, to_yaml(node), ov, collect_meta({"seed": cfg.seed}, _sys.argv))
        with Progress(console=console, transient=True) as bar:
            task = bar.add_task("bench rows", total=len(rl_plan(executor)) if rl else len(default_rows()))
            if rl:
                table = run_rl_bench(cfg, rl_steps, executor, address, on_row=lambda r: bar.advance(task))
            else:
                table = run_bench(cfg, calls, warmup, on_row=lambda r: bar.advance(task))
        name = "bench_rl.csv" if rl else "bench.csv"
        write_atomic(rf.path / name, lambda p: table.to_csv(p, index=False))
        if out is not None:
            write_atomic(out, lambda p: table.to_csv(p, index=False))
    console.print(_table("RL environment throughput" if rl else "bench (ms per controller call)", table.to_dict("records")))
    if (wheel_platform("daqp") or "").startswith("manylinux"):
        console.print("note: DAQP is the registry's generic x86-64 wheel; built for this CPU its QPs took 0.6 of the time here "
                      "(README, 'Solver speed')")
    console.print(f"run folder: {rf.final}")


def _bench_train(rollouts: int, n_envs: int, out: Optional[Path], overrides: list[str]) -> None:
    """``asnmpc bench --train``: a short training in the run folder, its time by part; print and write the table."""
    import sys as _sys

    from asnmpc.atomic import write_atomic
    from asnmpc.experiments.bench import train_breakdown
    from asnmpc.experiments.build import runs_root
    from asnmpc.experiments.config import to_yaml
    from asnmpc.experiments.env_factory import rl_overrides
    from asnmpc.experiments.rundir import collect_meta, run_folder, write_provenance

    if rollouts < 1 or n_envs < 1:
        raise UserError(f"--rollouts and --n-envs: expected >= 1, got {rollouts} and {n_envs}")
    cfg, node, ov = _compose({}, rl_overrides(overrides))
    with run_folder(runs_root(cfg), "bench", cfg.track.name, "train") as rf:
        write_provenance(rf.path, to_yaml(node), ov, collect_meta({"seed": cfg.seed, "rollouts": rollouts, "n_envs": n_envs}, _sys.argv))
        with console.status(f"training {rollouts} rollouts of {cfg.ppo.n_steps} x {n_envs} steps"):
            table, rate = train_breakdown(cfg, node, rollouts, n_envs, rf.path)
        write_atomic(rf.path / "bench_train.csv", lambda p: table.to_csv(p, index=False))
        if out is not None:
            write_atomic(out, lambda p: table.to_csv(p, index=False))
    console.print(_table(f"where the training's time goes: {rate:,.0f} steps/h", table.to_dict("records")))
    console.print(f"run folder: {rf.final}")


def _bench_oracle(intervals: int, out: Optional[Path], overrides: list[str]) -> None:
    """``asnmpc bench --oracle``: the oracle's cost on monteblanco under the accurate noise; print and write the table."""
    import sys as _sys

    from asnmpc.atomic import write_atomic
    from asnmpc.experiments.bench import oracle_cost
    from asnmpc.experiments.build import runs_root
    from asnmpc.experiments.config import to_yaml
    from asnmpc.experiments.controllers import CONTROLLERS, ORACLE
    from asnmpc.experiments.rundir import collect_meta, run_folder, write_provenance

    if intervals < 1:
        raise UserError(f"--intervals: expected >= 1, got {intervals}")
    cfg, node, ov = _compose({}, [*CONTROLLERS[ORACLE][0], "scenario=accurate", *overrides])
    cfg.oracle.check(cfg.controller.mpc.N)
    with run_folder(runs_root(cfg), "bench", cfg.track.name, "oracle") as rf:
        write_provenance(rf.path, to_yaml(node), ov, collect_meta({"seed": cfg.seed, "intervals": intervals}, _sys.argv))
        with console.status(f"timing the oracle's choice at {intervals} intervals, clairvoyant and sampled"):
            table = oracle_cost(cfg, intervals)
        write_atomic(rf.path / "bench_oracle.csv", lambda p: table.to_csv(p, index=False))
        if out is not None:
            write_atomic(out, lambda p: table.to_csv(p, index=False))
    console.print(_table("the oracle's cost (s)", table.to_dict("records")))
    console.print(f"run folder: {rf.final}")


def _bench_quality(out: Optional[Path], overrides: list[str]) -> None:
    """``asnmpc bench --quality``: both cases and the robustification on the real Monteblanco line; print and write the tables."""
    import json
    import sys as _sys

    from rich.progress import Progress

    from asnmpc.atomic import write_atomic, write_text_atomic
    from asnmpc.experiments.bench import (QUALITY_CASES, QUALITY_OVERRIDES, ROBUST_KAPPAS, ROBUST_MAX_RATIO, ROBUST_SEEDS,
                                          robustification_verdict, run_quality, run_robustification)
    from asnmpc.experiments.build import runs_root
    from asnmpc.experiments.config import to_yaml
    from asnmpc.experiments.rundir import collect_meta, run_folder, write_provenance

    base, node, ov = _compose({}, [*QUALITY_OVERRIDES, *overrides])
    with run_folder(runs_root(base), "bench", base.track.name, "quality") as rf:
        cases = []
        for case in QUALITY_CASES:
            cfg, _, _ = _compose({}, [*QUALITY_OVERRIDES, f"disturbance={case[0]}", *overrides])
            cases.append((cfg, case))
        robust = []
        for kappa in ROBUST_KAPPAS:
            for seed in ROBUST_SEEDS:
                cfg, _, _ = _compose({}, [*QUALITY_OVERRIDES, "disturbance=quality", f"controller.mpc.kappa={kappa}", f"seed={seed}", *overrides])
                robust.append((kappa, seed, cfg))
        write_provenance(rf.path, to_yaml(node), ov, collect_meta({"seed": base.seed, "robustification_seeds": list(ROBUST_SEEDS)}, _sys.argv))
        with Progress(console=console, transient=True) as bar:
            task = bar.add_task("quality runs", total=len(cases) + len(robust))
            table = run_quality(cases, on_row=lambda r: bar.advance(task))
            rob = run_robustification(robust, on_row=lambda r: bar.advance(task))
        verdict = robustification_verdict(rob)
        write_atomic(rf.path / "quality.csv", lambda p: table.to_csv(p, index=False))
        write_atomic(rf.path / "robustification.csv", lambda p: rob.to_csv(p, index=False))
        write_text_atomic(rf.path / "robustification.json", json.dumps(verdict, indent=2))
        if out is not None:
            write_atomic(out, lambda p: table.to_csv(p, index=False))
    console.print(_table("closed-loop quality on the real Monteblanco line (SNMPC, kappa 0.42, n_u 25)", table.to_dict("records")))
    console.print(_table("robustification under the quality noise (same noise at both kappa)", rob.to_dict("records")))
    console.print(_table(f"kappa {verdict['kappa_high']} against {verdict['kappa_low']}: max |e_lat| ratio <= {ROBUST_MAX_RATIO} and fewer steps with h > 1",
                         [verdict]))
    console.print(f"run folder: {rf.final}")


def _bench_estimator(seeds: int, workers: Optional[int], out: Optional[Path], overrides: list[str]) -> None:
    """``asnmpc bench --estimator``: ``seeds`` runs on each loop preset and a noise-free one each; tables and a plot."""
    import json
    import sys as _sys

    from rich.progress import Progress

    from asnmpc.analysis.plots import sigma_estimates
    from asnmpc.atomic import write_atomic, write_text_atomic
    from asnmpc.experiments.build import runs_root
    from asnmpc.experiments.config import to_yaml
    from asnmpc.experiments.estimator_bench import BASE, SETTLE_S, SIMS, TOLERANCE, run_estimator_bench
    from asnmpc.experiments.rundir import collect_meta, run_folder, write_provenance

    if seeds < 1:
        raise UserError(f"--seeds: expected at least 1, got {seeds}")
    base, node, ov = _compose({}, [*BASE, *overrides])
    for sim in SIMS:  # every config composes before anything runs
        _compose({}, [*BASE, f"sim={sim}", *overrides])
    with run_folder(runs_root(base), "bench", base.track.name, "estimator") as rf:
        write_provenance(rf.path, to_yaml(node), ov, collect_meta({"seeds": list(range(seeds)), "sims": list(SIMS)}, _sys.argv))
        with Progress(console=console, transient=True) as bar:
            task = bar.add_task("estimator runs", total=(seeds + 1) * len(SIMS))
            periods, table, errors, series = run_estimator_bench(seeds, overrides, workers, on_run=lambda: bar.advance(task))
        write_atomic(rf.path / "estimator_periods.csv", lambda p: periods.to_csv(p, index=False))
        write_atomic(rf.path / "estimator.csv", lambda p: table.to_csv(p, index=False))
        write_text_atomic(rf.path / "model_error.json", json.dumps(errors, indent=2))
        sigma_estimates(series, rf.path / "estimator.png")
        if out is not None:
            write_atomic(out, lambda p: table.to_csv(p, index=False))
    console.print(_table(f"online noise estimate: |relative error| {SETTLE_S:g} s into each period (target <= {TOLERANCE:g} for v_lon, v_lat, "
                         f"psi_dot) and after", table.to_dict("records")))
    console.print(f"run folder: {rf.final}")


def main() -> None:
    """Entry point: a user's mistake or a full disk is one line on stderr and exit code 2; a stopped training or study
    (Ctrl-C, SIGTERM) says how to continue it and exits 130."""
    pin_blas_env()  # before numpy is imported by any command
    interrupt_on_sigterm()
    try:
        try:
            app()
        except OSError as e:  # a file written outside asnmpc.atomic (a library's log) on a full disk
            if e.errno not in FULL:
                raise
            raise disk_full(e.filename, e) from None
    except UserError as e:
        err_console.print(f"error: {e}", markup=False, highlight=False, soft_wrap=True)
        sys.exit(2)
    except Interrupted as e:
        err_console.print(str(e), markup=False, highlight=False, soft_wrap=True)
        sys.exit(130)


if __name__ == "__main__":
    main()
