"""The command line end to end: tracks, import, simulate, and one-line errors without tracebacks."""

import json
import subprocess

import numpy as np
import pandas as pd
import pytest
from cli_run import run_cli


def test_tracks_list_shows_builtins():
    r = run_cli("tracks", "list")
    assert r.returncode == 0, r.stderr
    for name in ("monteblanco", "modena", "lvms", "circle", "oval"):
        assert name in r.stdout


def test_import_shared_and_use_by_name(shared_dir, tmp_path):
    r = run_cli("tracks", "import", str(shared_dir / "track_monteblanco.json"), "--raceline", str(shared_dir / "reftraj_monteblanco_edgar.json"), "--name", "mb_real")
    assert r.returncode == 0, r.stderr
    assert "2376.9 m" in r.stdout or "2377" in r.stdout
    r = run_cli("tracks", "show", "mb_real")
    assert r.returncode == 0 and "37.5" in r.stdout
    png = tmp_path / "mb.png"
    r = run_cli("tracks", "plot", "mb_real", "--out", str(png))
    assert r.returncode == 0 and png.stat().st_size > 10_000


def test_import_to_a_file_writes_it_once(shared_dir, tmp_path):
    """``--out`` writes the project-format file there (as the shipped monteblanco was made), not over an existing one."""
    out = tmp_path / "mb.yaml"
    args = ("tracks", "import", str(shared_dir / "track_monteblanco.json"), "--name", "mb", "--out", str(out), "--description", "a test")
    r = run_cli(*args)
    assert r.returncode == 0 and out.is_file(), r.stderr
    assert "description: a test" in out.read_text()
    r = run_cli("tracks", "show", str(out))
    assert r.returncode == 0 and "2377" in r.stdout
    before = out.read_bytes()
    r = run_cli(*args)
    assert r.returncode == 2 and r.stderr.strip() == f"error: --out {out}: exists already (use --overwrite)"
    assert out.read_bytes() == before


def test_simulate_writes_a_run_folder(tmp_path):
    r = run_cli("simulate", "--track", "modena", "sim.duration_s=4", f"paths.runs_dir={tmp_path}")
    assert r.returncode == 0, r.stderr
    assert "max_abs_e_lat_m" in r.stdout
    (folder,) = (tmp_path / "simulate").iterdir()
    for f in ("config.yaml", "overrides.yaml", "meta.json", "summary.json", "log.parquet"):
        assert (folder / f).is_file(), f
    meta = json.loads((folder / "meta.json").read_text())
    assert meta["seeds"] == {"seed": 0} and "casadi" in meta["versions"] and meta["cpu"]
    assert len(pd.read_parquet(folder / "log.parquet")) == 200
    assert "name: modena" in (folder / "config.yaml").read_text()


def test_simulate_snmpc_under_paper_noise(tmp_path):
    r = run_cli("simulate", "--controller", "snmpc", "--disturbance", "paper", "--track", "modena", "sim.duration_s=3", f"paths.runs_dir={tmp_path}")
    assert r.returncode == 0, r.stderr
    (folder,) = (tmp_path / "simulate").iterdir()
    log = pd.read_parquet(folder / "log.parquet")
    assert set(log["status"]) <= {"ok", "qp_failure", "nan", "infeasible"}
    assert {"kappa", "n_u", "max_slack", "eval_ms", "qp_ms"} <= set(log.columns)
    assert (log["kappa"] == 0.42).all() and (log["n_u"] == 25).all()
    assert (folder / "sigma_schedule.csv").is_file()


def test_bench_runs_and_writes_its_table(tmp_path):
    out = tmp_path / "b.csv"
    r = run_cli("bench", "--calls", "20", "--warmup", "5", "--out", str(out), f"paths.runs_dir={tmp_path}")
    assert r.returncode == 0, r.stderr
    table = pd.read_csv(out)
    assert list(table.columns[:12]) == ["controller", "n_u", "kappa", "calls", "median_ms", "p95_ms", "p99_ms", "max_ms", "eval_ms", "qp_ms", "lap_wall_s", "build_s"]
    assert list(table["n_u"]) == [0, 5, 25, 38] and (table["calls"] == 20).all()
    assert (table["median_ms"] > 0).all()
    (folder,) = (tmp_path / "bench").iterdir()
    assert (folder / "bench.csv").is_file() and (folder / "meta.json").is_file()


def test_bench_rl_rows(tmp_path):
    r = run_cli("bench", "--rl", "--rl-steps", "2", "rl.time_limit_s=5", "controller.mpc.N=12", "controller.mpc.n_u=8",
                "--out", str(tmp_path / "rl.csv"), f"paths.runs_dir={tmp_path}")
    assert r.returncode == 0, r.stderr
    table = pd.read_csv(tmp_path / "rl.csv")
    assert list(table["workers"]) == [1, 2] and list(table["executor"]) == ["local", "local"] and (table["vs_local"] == 1).all()
    assert (table["env_steps_per_s"] > 0).all()
    assert np.allclose(table["mpc_calls_per_s"] / table["env_steps_per_s"], round(0.8 * 12 * 0.08 / 0.02))


def test_run_folders_claimed_at_once_are_distinct(tmp_path):
    """Processes started in the same second (here: 8 at once) each get their own folder.

    The pool is closed and joined, not terminated: a SIGTERM sent to a worker still starting on a loaded machine
    is lost when this process has a Python SIGTERM handler (Ray's, from an in-process ``--executor ray`` test),
    and terminate() then waits for that worker forever."""
    import multiprocessing as mp

    from asnmpc.experiments.rundir import persistent_run_folder

    pool = mp.get_context("fork").Pool(8)
    try:
        folders = pool.starmap(persistent_run_folder, [(tmp_path, "simulate", "modena")] * 8)
    finally:
        pool.close()
        pool.join()
    assert len(set(folders)) == 8 and all(f.is_dir() for f in folders)
    assert sorted(p.name for p in (tmp_path / "simulate").iterdir()) == sorted(f.name for f in folders)


def test_bench_quality_runs_on_the_shipped_real_line(tmp_path):
    r = run_cli("bench", "--quality", "sim.duration_s=1", f"paths.runs_dir={tmp_path}")
    assert r.returncode == 0, r.stderr
    (folder,) = (tmp_path / "bench").iterdir()
    table = pd.read_csv(folder / "quality.csv")
    assert list(table.disturbance) == ["none", "quality"]
    met = (table.max_abs_e_lat_m <= table.target_max_m) & (table.rms_e_lat_m <= table.target_rms_m) & (table.failed_calls == 0)
    assert (table.met == met).all()
    robust = pd.read_csv(folder / "robustification.csv")
    assert sorted(zip(robust.kappa, robust.seed)) == [(0.03, 1), (0.03, 2), (0.42, 1), (0.42, 2)]
    verdict = json.loads((folder / "robustification.json").read_text())
    m = robust.groupby("kappa").max_abs_e_lat_m.mean()
    assert verdict["max_ratio"] == pytest.approx(m[0.42] / m[0.03])
    assert "monteblanco" in folder.name and (folder / "config.yaml").is_file()


def test_bench_train_times_every_part_and_they_add_up_to_the_wall_time(tmp_path):
    """A tiny training (2 rollouts of 16 x 2 steps, a selection at the start and after 32 steps): every part is
    timed, the parts add up to the measured wall time within 5 %, and the steps/h is the steps over it."""
    from asnmpc.rl.profile import PARTS

    tiny = ["ppo.n_steps=16", "ppo.batch_size=16", "ppo.eval_every=32", "ppo.eval_episodes=2", "rl.time_limit_s=12", "controller.mpc.N=12",
            "controller.mpc.n_u=8", "sim.duration_s=10"]
    r = run_cli("bench", "--train", "--rollouts", "2", "--n-envs", "2", *tiny, f"paths.runs_dir={tmp_path}")
    assert r.returncode == 0, r.stderr
    (folder,) = (tmp_path / "bench").iterdir()
    table = pd.read_csv(folder / "bench_train.csv")
    assert list(table.columns) == ["part", "seconds", "s_per_1000_steps", "share"]
    parts = table.set_index("part").loc[list(PARTS)]
    assert (parts.seconds >= 0).all() and (parts.loc[["env_step", "ppo_update", "selection", "checkpoints", "start_up"], "seconds"] > 0).all()
    wall = table.iloc[-1]
    assert wall.part.startswith("wall (64 steps, ")
    assert parts.seconds.sum() == pytest.approx(wall.seconds, rel=0.05)
    assert parts.s_per_1000_steps.to_numpy() == pytest.approx(parts.seconds.to_numpy() * 1000 / 64)
    assert f"{64 / wall.seconds * 3600:,.0f} steps/h" in wall.part
    assert (folder / "config.yaml").is_file() and (folder / "train").is_dir()


def test_bench_oracle_times_its_choice_per_interval_and_per_candidate(tmp_path):
    r = run_cli("bench", "--oracle", "--intervals", "1", "controller.mpc.N=12", "controller.mpc.n_u=8", "oracle.kappa=[0,0.4]",
                "oracle.n_u=[4,8]", "oracle.draws=2", f"paths.runs_dir={tmp_path}")
    assert r.returncode == 0, r.stderr
    (folder,) = (tmp_path / "bench").iterdir()
    table = pd.read_csv(folder / "bench_oracle.csv").set_index("noise")
    assert list(table.index) == ["clairvoyant", "sampled"] and (table.candidates == 4).all()
    assert list(table.draws) == [1, 2] and (table.lookahead == 2).all() and (table.s_per_interval > 0).all()
    assert (table.s_per_candidate_run * table.candidates * table.draws).to_numpy() == pytest.approx(table.s_per_interval.to_numpy())


@pytest.mark.slow
def test_bench_quality_meets_the_authors_loop_targets(tmp_path):
    """The whole check on the real Monteblanco line (about 1 min): the paper's W under sim=paper tracks
    within the authors' figures, and kappa 0.42 costs at most 10 % against 0.03 with fewer steps h > 1."""
    r = run_cli("bench", "--quality", f"paths.runs_dir={tmp_path}")
    assert r.returncode == 0, r.stderr
    (folder,) = (tmp_path / "bench").iterdir()
    table = pd.read_csv(folder / "quality.csv").set_index("disturbance")
    assert table.loc["none", "max_abs_e_lat_m"] <= 0.80 and table.loc["none", "rms_e_lat_m"] <= 0.20
    assert table.loc["quality", "max_abs_e_lat_m"] <= 0.80 and table.loc["quality", "rms_e_lat_m"] <= 0.25
    assert (table.failed_calls == 0).all()
    assert json.loads((folder / "robustification.json").read_text())["met"]


def test_the_help_names_every_controller_and_the_ablation_defaults():
    from typer.testing import CliRunner

    from asnmpc.cli import app
    from asnmpc.experiments.controllers import ABLATION_DEFAULTS, CONTROLLERS

    def option_help(command: str) -> str:
        out = CliRunner().invoke(app, [command, "--help"], env={"COLUMNS": "400"}).output
        return " ".join(line.strip(" │") for line in out.splitlines() if "--controller" in line)

    named = set(option_help("eval").replace(",", " ").split())
    assert set(CONTROLLERS) <= named
    assert f"(default: {', '.join(ABLATION_DEFAULTS)})" in option_help("ablate")
    assert set(ABLATION_DEFAULTS) <= set(CONTROLLERS)


def test_the_dirty_flag_is_about_the_code_not_the_results_under_runs(tmp_path, monkeypatch):
    """A committed training folder that goes on changing under ``runs/`` leaves ``git_dirty`` clear; a changed
    source file sets it."""
    from asnmpc.experiments import rundir

    def git(*args):
        subprocess.run(["git", "-c", "user.email=t@t", "-c", "user.name=t", *args], cwd=tmp_path, check=True, capture_output=True)

    (tmp_path / "runs" / "train").mkdir(parents=True)
    (tmp_path / "code.py").write_text("x = 1\n")
    (tmp_path / "runs" / "train" / "eval.csv").write_text("0,1.0\n")
    git("init", "-q")
    git("add", "-A")
    git("commit", "-qm", "start")
    monkeypatch.setattr(rundir, "REPO_ROOT", tmp_path)
    assert rundir.collect_meta({}, [])["git_dirty"] is False
    (tmp_path / "runs" / "train" / "eval.csv").write_text("0,1.0\n4096,0.9\n")
    assert rundir.collect_meta({}, [])["git_dirty"] is False
    (tmp_path / "code.py").write_text("x = 2\n")
    assert rundir.collect_meta({}, [])["git_dirty"] is True


def test_the_meta_names_the_wheel_platform_of_the_compiled_packages():
    """``wheel_platforms`` reads each package's WHEEL record: a pure-Python wheel is ``any``, a compiled one a
    Linux platform (``manylinux...`` from a registry, ``linux_x86_64`` when built here), a missing package None."""
    from asnmpc.experiments import rundir

    assert rundir.wheel_platform("typer") == "any"
    assert rundir.wheel_platform("no-such-package-here") is None
    platforms = rundir.collect_meta({}, [])["wheel_platforms"]
    assert set(platforms) == set(rundir.BUILT_PACKAGES)
    assert all("linux" in tag for tag in platforms.values())
