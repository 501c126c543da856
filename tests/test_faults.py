"""Damaged files the tool reads back: one error line, exit code 2, no traceback, nothing half-written, and no
worker left behind (the processes are found through /proc by the run's own temporary folder in their command line)."""

from __future__ import annotations

import shutil
import subprocess
import time
from pathlib import Path

import pytest
from cli_run import run_cli

from asnmpc.experiments.agents import AGENTS_DIR

PPO_AGENT = "uph"  # a shipped agent trained with PPO: its folder is a resumable PPO run


def _processes_naming(marker: str) -> list[int]:
    """The live processes whose command line holds ``marker``."""
    found = []
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            cmdline = (proc / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if marker in cmdline:
            found.append(int(proc.name))
    return found


def _one_error_line(r, needle: str, marker: str) -> None:
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 2, r.stderr
    assert len(lines) == 1 and lines[0].startswith("error: ") and needle in lines[0], r.stderr
    assert "Traceback" not in r.stderr + r.stdout
    deadline = time.monotonic() + 5.0
    while _processes_naming(marker) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not _processes_naming(marker), "a process of the command outlived it"


def _truncate(path: Path, size: int) -> None:
    data = path.read_bytes()
    path.write_bytes(data[:size])


def test_a_truncated_checkpoint_ends_train_resume_with_one_line_and_no_workers(tmp_path):
    """Found: a last.zip cut to 2,000 bytes printed a traceback and hung, its workers outliving the command."""
    run = _copy_run(AGENTS_DIR / PPO_AGENT, tmp_path)
    before = (run / "eval.csv").read_bytes()
    _truncate(run / "checkpoints" / "last.zip", 2000)
    r = run_cli("train", "--resume", str(run), "--steps", "200000", f"paths.runs_dir={tmp_path}", timeout=180)
    _one_error_line(r, f"checkpoint {run / 'checkpoints' / 'last.zip'}: damaged", str(tmp_path))
    assert "asnmpc train --resume asnmpc/agents/" in r.stderr
    assert (run / "eval.csv").read_bytes() == before  # the logs are not rewound for a checkpoint that was not read


@pytest.mark.parametrize("damage", ["truncated zip", "not a zip", "layout not JSON", "layout not a layout"])
def test_a_damaged_policy_ends_eval_with_one_line(tmp_path, damage):
    """Found: a policy.zip cut short, and an intact one whose layout.json is not JSON, ended eval in a traceback."""
    folder = tmp_path / "policy"
    folder.mkdir()
    for name in ("policy.zip", "layout.json"):
        shutil.copy2(AGENTS_DIR / "both" / name, folder / name)
    needle = {"truncated zip": "policy file", "not a zip": "policy file", "layout not JSON": "layout.json: damaged, not valid JSON",
              "layout not a layout": "layout.json: damaged, expected a JSON object with 'action'"}[damage]
    if damage == "truncated zip":
        _truncate(folder / "policy.zip", 5000)
    elif damage == "not a zip":
        (folder / "policy.zip").write_text("a text file, not a zip")
    elif damage == "layout not JSON":
        (folder / "layout.json").write_text("{not json")
    else:
        (folder / "layout.json").write_text("[1, 2, 3]")
    r = run_cli("eval", "--track", "oval", "--seeds", "1", "--controller", "asnmpc", "--policy", f"asnmpc={folder / 'policy.zip'}",
                "sim.duration_s=1", f"paths.runs_dir={tmp_path / 'runs'}", timeout=180)
    _one_error_line(r, needle, str(tmp_path))
    assert not (tmp_path / "runs").exists()


@pytest.mark.parametrize("name", ["train.json"])
def test_a_damaged_training_record_ends_train_resume_with_one_line(tmp_path, name):
    run = _copy_run(AGENTS_DIR / PPO_AGENT, tmp_path)
    (run / name).write_text('{"n_envs": ')
    r = run_cli("train", "--resume", str(run), "--steps", "200000", f"paths.runs_dir={tmp_path}", timeout=180)
    _one_error_line(r, f"{run / name}: damaged, not valid JSON", str(tmp_path))


def test_a_damaged_selection_record_stops_the_started_workers(tmp_path):
    """eval.json is read after the training's workers have started: they are stopped, and the line names the file."""
    run = _copy_run(AGENTS_DIR / PPO_AGENT, tmp_path)
    (run / "eval.json").write_text("[]")
    r = run_cli("train", "--resume", str(run), "--steps", "200000", f"paths.runs_dir={tmp_path}", timeout=300)
    _one_error_line(r, f"{run / 'eval.json'}: damaged, expected a JSON object with 'best_score'", str(tmp_path))


def test_a_damaged_plan_ends_eval_resume_with_one_line(tmp_path):
    r = run_cli("eval", "--track", "oval", "--seeds", "1", "--controller", "nmpc", "sim.duration_s=0.1", f"paths.runs_dir={tmp_path}")
    assert r.returncode == 0, r.stderr
    (folder,) = (tmp_path / "eval").iterdir()
    (folder / "plan.json").write_bytes((folder / "plan.json").read_bytes()[:20])
    before = sorted(p.name for p in folder.iterdir())
    r = run_cli("eval", "--track", "oval", "--seeds", "1", "--controller", "nmpc", "sim.duration_s=0.1", f"paths.runs_dir={tmp_path}",
                "--resume", str(folder))
    _one_error_line(r, f"{folder / 'plan.json'}: damaged, not valid JSON", str(tmp_path))
    assert sorted(p.name for p in folder.iterdir()) == before


def test_a_damaged_state_ends_agents_status_with_one_line(tmp_path):
    run = _copy_run(AGENTS_DIR / PPO_AGENT, tmp_path)
    (run / "checkpoints" / "state.json").write_text("")
    r = run_cli("agents", "status", str(run), timeout=120)
    _one_error_line(r, f"{run / 'checkpoints' / 'state.json'}: damaged, not valid JSON", str(tmp_path))


# --- checkpoints: the one before the last is kept, and offered when the last is damaged -------------------------

TINY_TRAIN = ["--track", "oval", "--n-envs", "1", "ppo.n_steps=8", "ppo.batch_size=8", "ppo.n_epochs=1", "ppo.checkpoint_every=8",
              "ppo.eval_every=0", "rl.time_limit_s=3", "sim.duration_s=5", "controller.mpc.N=12", "controller.mpc.n_u=8"]


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    """A 16-step training (checkpoints at 0, 8 and 16 steps: last.zip at 16, previous.zip at 8); copy before changing."""
    root = tmp_path_factory.mktemp("tiny-faults")
    r = run_cli("train", *TINY_TRAIN, "--steps", "16", f"paths.runs_dir={root}")
    assert r.returncode == 0, r.stderr
    (folder,) = (root / "train").iterdir()
    return folder


def _copy_run(run: Path, tmp_path: Path) -> Path:
    return Path(shutil.copytree(run, tmp_path / "run"))


def _steps(path: Path) -> int:
    from asnmpc.rl.checkpoint import read_resume_state

    return read_resume_state(path)["num_timesteps"]


def test_a_training_keeps_the_checkpoint_before_the_last(tiny_run):
    checkpoints = tiny_run / "checkpoints"
    assert _steps(checkpoints / "last.zip") == 16 and _steps(checkpoints / "previous.zip") == 8


def test_a_damaged_last_checkpoint_offers_the_previous_one(tiny_run, tmp_path):
    run = _copy_run(tiny_run, tmp_path)
    _truncate(run / "checkpoints" / "last.zip", 3000)
    r = run_cli("train", "--resume", str(run), "--steps", "24")
    _one_error_line(r, f"checkpoint {run / 'checkpoints' / 'last.zip'}: damaged", str(tmp_path))
    assert f"asnmpc train --resume {run} --from previous" in r.stderr


def test_a_missing_last_checkpoint_beside_a_previous_one_is_not_a_silent_restart(tiny_run, tmp_path):
    run = _copy_run(tiny_run, tmp_path)
    (run / "checkpoints" / "last.zip").unlink()
    r = run_cli("train", "--resume", str(run), "--steps", "24")
    _one_error_line(r, "last.zip: missing; resume from the checkpoint before it", str(tmp_path))


def test_resuming_from_the_previous_checkpoint_gives_the_uninterrupted_training(tiny_run, tmp_path):
    """From the 8-step checkpoint to 16 steps again: the same policy as the run that was never resumed, bit for bit."""
    import torch
    from stable_baselines3 import PPO

    run = _copy_run(tiny_run, tmp_path)
    (run / "checkpoints" / "last.zip").write_text("overwritten")
    r = run_cli("train", "--resume", str(run), "--from", "previous", "--steps", "16")
    assert r.returncode == 0, r.stderr
    assert _steps(run / "checkpoints" / "last.zip") == 16 and _steps(run / "checkpoints" / "previous.zip") == 8
    resumed, uninterrupted = (PPO.load(str(p / "policy.zip"), device="cpu").policy.state_dict() for p in (run, tiny_run))
    assert resumed.keys() == uninterrupted.keys()
    assert all(torch.equal(resumed[k], uninterrupted[k]) for k in resumed)


@pytest.mark.parametrize("case", ["no previous", "unknown", "without --resume"])
def test_a_bad_from_is_one_line(tmp_path, case):
    run = _copy_run(AGENTS_DIR / PPO_AGENT, tmp_path)
    (run / "checkpoints" / "previous.zip").unlink(missing_ok=True)
    args, needle = {"no previous": (["--resume", str(run), "--from", "previous"], "--from previous: "),
                    "unknown": (["--resume", str(run), "--from", "first"], "--from: expected one of last, previous"),
                    "without --resume": (["--from", "previous"], "--from previous: expected with --resume")}[case]
    r = run_cli("train", *args, f"paths.runs_dir={tmp_path / 'runs'}", timeout=180)
    _one_error_line(r, needle, str(tmp_path))
    assert not (tmp_path / "runs").exists()


def test_a_checkpoint_that_is_not_a_zip_is_one_line(tmp_path):
    run = _copy_run(AGENTS_DIR / PPO_AGENT, tmp_path)
    (run / "checkpoints" / "last.zip").write_text("not a zip")
    r = run_cli("train", "--resume", str(run), "--steps", "200000", timeout=180)
    _one_error_line(r, f"checkpoint {run / 'checkpoints' / 'last.zip'}: damaged", str(tmp_path))


def test_a_checkpoint_of_another_shape_stops_the_started_workers(tmp_path):
    """both-robust's checkpoint in uph's run folder: its action space is not uph's, which shows only once the workers run."""
    run = _copy_run(AGENTS_DIR / PPO_AGENT, tmp_path)
    shutil.copy2(AGENTS_DIR / "both-robust" / "checkpoints" / "last.zip", run / "checkpoints" / "last.zip")
    r = run_cli("train", "--resume", str(run), "--steps", "200000", timeout=300)
    _one_error_line(r, f"checkpoint {run / 'checkpoints' / 'last.zip'}: not a readable PPO model", str(tmp_path))


def test_a_damaged_evaluation_log_ends_train_resume_with_one_line(tiny_run, tmp_path):
    run = _copy_run(tiny_run, tmp_path)
    (run / "eval.csv").write_text("steps;score\n1;2\n")
    r = run_cli("train", "--resume", str(run), "--steps", "24")
    _one_error_line(r, f"{run / 'eval.csv'}: damaged, expected the CSV log", str(tmp_path))


# --- studies on --resume -----------------------------------------------------------------------------------------

def _finished_eval(tmp_path: Path, *extra: str) -> Path:
    r = run_cli("eval", "--track", "oval", "--seeds", "1", "--workers", "1", "sim.duration_s=0.5", f"paths.runs_dir={tmp_path}", *extra)
    assert r.returncode == 0, r.stderr
    (folder,) = (tmp_path / "eval").iterdir()
    return folder


@pytest.mark.parametrize("damage", ["not JSON", "not a job's"])
def test_a_damaged_job_summary_ends_eval_resume_with_one_line(tmp_path, damage):
    folder = _finished_eval(tmp_path, "--controller", "nmpc")
    (job,) = (folder / "jobs").iterdir()
    (job / "summary.json").write_text('{"max_abs' if damage == "not JSON" else '{"controller": "nmpc"}')
    before = (folder / "runs.csv").read_bytes()
    r = run_cli("eval", "--track", "oval", "--seeds", "1", "--workers", "1", "sim.duration_s=0.5", f"paths.runs_dir={tmp_path}",
                "--controller", "nmpc", "--resume", str(folder))
    _one_error_line(r, f"{job / 'summary.json'}: damaged", str(tmp_path))
    assert "delete that job's folder" in r.stderr and (folder / "runs.csv").read_bytes() == before


def test_a_damaged_oracle_table_ends_eval_resume_with_one_line(tmp_path):
    oracle = ["--controller", "asnmpc-oracle", "oracle.kappa=[0]", "oracle.n_u=[5,25]", "rl.time_limit_s=1"]
    folder = _finished_eval(tmp_path, *oracle)
    (job,) = (folder / "jobs").iterdir()
    (job / "oracle.csv").write_text("interval,t_s\n0,0.0\n")
    r = run_cli("eval", "--track", "oval", "--seeds", "1", "--workers", "1", "sim.duration_s=0.5", f"paths.runs_dir={tmp_path}", *oracle,
                "--resume", str(folder))
    _one_error_line(r, f"{job / 'oracle.csv'}: damaged, without the columns", str(tmp_path))


def test_a_plan_that_is_not_a_plan_ends_ablate_resume_with_one_line(tmp_path):
    from cli_run import QUICK_ABLATE

    folder = tmp_path / "ablate" / "study"
    folder.mkdir(parents=True)
    (folder / "plan.json").write_text("[]")
    r = run_cli(*QUICK_ABLATE, f"paths.runs_dir={tmp_path}", "--resume", str(folder))
    _one_error_line(r, f"{folder / 'plan.json'}: damaged, expected a JSON object with 'command'", str(tmp_path))
    assert [p.name for p in folder.iterdir()] == ["plan.json"]


def test_a_killed_job_worker_ends_eval_with_one_line_and_no_worker(tmp_path):
    """A pool worker killed mid-job (out of memory, by hand): the command says so and how to resume, and ends."""
    import os
    import signal

    from cli_run import start_cli

    # Jobs of 2,000 s (tens of seconds each here), so that the kill meets a worker inside its first job however fast
    # the machine: the command ends at the kill, not at the jobs' end.
    proc = start_cli("eval", "--track", "oval", "--seeds", "4", "--workers", "2", "--controller", "nmpc", "sim.duration_s=2000",
                     f"paths.runs_dir={tmp_path}", stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    workers: list[int] = []
    while time.monotonic() < deadline and len(workers) < 2:
        time.sleep(0.5)
        workers = [p for p in _processes_naming(str(tmp_path)) if p != proc.pid]
    assert workers, "the eval's workers did not start"
    time.sleep(3.0)  # into their first jobs
    os.kill(max(workers), signal.SIGKILL)
    _, stderr = proc.communicate(timeout=60)
    r = subprocess.CompletedProcess(proc.args, proc.returncode, "", stderr)
    _one_error_line(r, "a job's worker process died", str(tmp_path))
    assert "--resume" in stderr


# --- tracks --------------------------------------------------------------------------------------------------------

@pytest.fixture
def damaged_stored_track(tmp_path):
    from asnmpc.paths import data_home

    r = run_cli("tracks", "generate", "--name", "gen5", "--seed", "5")
    assert r.returncode == 0, r.stderr
    (path,) = (data_home() / "tracks").glob("gen5.*")
    path.write_text(path.read_text()[: len(path.read_text()) // 2])
    return path


def test_a_damaged_stored_track_ends_tracks_list_with_one_line(damaged_stored_track, tmp_path):
    r = run_cli("tracks", "list")
    _one_error_line(r, str(damaged_stored_track), str(tmp_path))


def test_a_damaged_stored_track_ends_eval_with_one_line(damaged_stored_track, tmp_path):
    r = run_cli("eval", "--track", "gen5", "--seeds", "1", "--controller", "nmpc", f"paths.runs_dir={tmp_path / 'runs'}")
    _one_error_line(r, str(damaged_stored_track), str(tmp_path))
    assert not (tmp_path / "runs").exists()


# --- the solver cache: a library that is not the one built is built again, never loaded ----------------------------

CACHE_PROBE = """
import json, sys
import casadi as ca
from asnmpc.native import compiled
x = ca.SX.sym("x", 2)
f = ca.Function(sys.argv[2], [x], [ca.sin(x) * x[0]])
g, info = compiled(f, sys.argv[1])
print(json.dumps({**info, "value": [float(v) for v in g([0.5, 2.0]).full().ravel()]}))
"""


def _probe(cache: Path, name: str = "fault_probe") -> dict:
    import json
    import sys

    out = subprocess.run([sys.executable, "-c", CACHE_PROBE, str(cache), name], capture_output=True, text=True, timeout=300, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_a_damaged_cached_library_is_built_again(tmp_path):
    """Truncated, replaced by another library, or cached without its digest: each is built again, then reused."""
    import math

    first = _probe(tmp_path)
    lib = Path(first["path"])
    assert first["mode"] == "compiled" and first["build_s"] > 0
    other = Path(_probe(tmp_path, "other_probe")["path"]).read_bytes()
    for damage in ("truncated", "another library", "no digest"):
        if damage == "truncated":
            _truncate(lib, 1000)
        elif damage == "another library":
            lib.write_bytes(other)
        else:
            lib.with_suffix(".sha256").unlink()
        again = _probe(tmp_path)
        assert again["mode"] == "compiled" and again["build_s"] > 0 and again["path"] == str(lib), damage
        assert again["value"] == pytest.approx([math.sin(0.5) * 0.5, math.sin(2.0) * 0.5], abs=1e-15), damage
    assert _probe(tmp_path)["build_s"] == 0.0  # and then reused


# --- a full disk: one line, the earlier file intact, and --resume goes on ------------------------------------------

def test_a_full_disk_keeps_the_earlier_file(tmp_path):
    """Writing to /dev/full fails as a full disk does (ENOSPC): the file keeps its old content, no temporary is left."""
    from asnmpc.atomic import write_atomic
    from asnmpc.errors import DiskFull

    path = tmp_path / "runs.csv"
    path.write_text("old")

    def write(_tmp: Path) -> None:
        with open("/dev/full", "w") as f:
            f.write("new" * 10_000)

    with pytest.raises(DiskFull, match=f"{path}: not written .No space left on device"):
        write_atomic(path, write)
    assert path.read_text() == "old" and [p.name for p in tmp_path.iterdir()] == ["runs.csv"]


def test_an_atomic_write_gets_the_mode_of_a_plain_open(tmp_path):
    """A result is as readable as a file the user writes (0o666 less the umask), over an old file too."""
    import os
    import stat

    from asnmpc.atomic import write_text_atomic

    for umask in (0o022, 0o077, 0o002):
        old = os.umask(umask)
        try:
            write_text_atomic(tmp_path / "atomic.csv", "new")
            (tmp_path / "plain.csv").write_text("new")
        finally:
            os.umask(old)
        modes = {stat.S_IMODE((tmp_path / name).stat().st_mode) for name in ("atomic.csv", "plain.csv")}
        assert modes == {0o666 & ~umask}, oct(umask)
        (tmp_path / "plain.csv").unlink()


def _limited(limit_bytes: int, *args: str) -> subprocess.CompletedProcess:
    """The CLI with a file-size limit (RLIMIT_FSIZE): a write beyond it fails with EFBIG, as on a full disk."""
    import resource
    import sys

    cap = lambda: resource.setrlimit(resource.RLIMIT_FSIZE, (limit_bytes, limit_bytes))  # noqa: E731
    return subprocess.run([sys.executable, "-m", "asnmpc.cli", *args], capture_output=True, text=True, preexec_fn=cap, timeout=300)


def test_a_full_disk_during_a_checkpoint_keeps_the_last_one_and_resume_goes_on(tiny_run, tmp_path):
    run = _copy_run(tiny_run, tmp_path)
    before = (run / "checkpoints" / "last.zip").read_bytes()
    r = _limited(100_000, "train", "--resume", str(run), "--steps", "32")  # a checkpoint is about 240 kB
    _one_error_line(r, "not written (File too large)", str(tmp_path))
    assert (run / "checkpoints" / "last.zip").read_bytes() == before
    r = run_cli("train", "--resume", str(run), "--steps", "32")
    assert r.returncode == 0, r.stderr
    assert _steps(run / "checkpoints" / "last.zip") == 32


def test_a_full_disk_during_an_eval_leaves_no_half_file_and_resume_finishes_it(tmp_path):
    args = ["eval", "--track", "oval", "--seeds", "2", "--workers", "2", "--controller", "nmpc", "sim.duration_s=1"]
    reference = _finished_eval(tmp_path / "reference", "--seeds", "2", "--controller", "nmpc", "sim.duration_s=1")
    r = _limited(20_000, *args, f"paths.runs_dir={tmp_path / 'runs'}")  # a job's log is about 40 kB
    _one_error_line(r, "log.parquet: not written (File too large)", str(tmp_path))
    (folder,) = (tmp_path / "runs" / "eval").iterdir()
    assert not list(folder.rglob("log.parquet")) and not list(folder.rglob("*.tmp")) and not (folder / "runs.csv").exists()
    r = run_cli(*args, f"paths.runs_dir={tmp_path / 'runs'}", "--resume", str(folder))
    assert r.returncode == 0, r.stderr
    import pandas as pd

    timing = ["solve_ms_mean", "solve_ms_p99"]
    got, want = (pd.read_csv(f / "runs.csv").drop(columns=timing) for f in (folder, reference))
    pd.testing.assert_frame_equal(got, want)


# --- files of other kinds where a policy is expected ---------------------------------------------------------------

def test_a_zip_that_is_not_a_policy_ends_eval_with_one_line(tmp_path):
    import zipfile

    folder = tmp_path / "policy"
    folder.mkdir()
    shutil.copy2(AGENTS_DIR / "both" / "layout.json", folder / "layout.json")
    with zipfile.ZipFile(folder / "policy.zip", "w") as z:
        z.writestr("notes.txt", "a zip, but not of a PPO model")
    r = run_cli("eval", "--track", "oval", "--seeds", "1", "--controller", "asnmpc", "--policy", f"asnmpc={folder / 'policy.zip'}",
                "sim.duration_s=1", f"paths.runs_dir={tmp_path / 'runs'}", timeout=180)
    _one_error_line(r, "not a readable PPO model", str(tmp_path))
    assert not (tmp_path / "runs").exists()


def test_shipping_a_run_whose_policy_is_damaged_is_one_line(tiny_run, tmp_path):
    run = _copy_run(tiny_run, tmp_path)
    assert not (run / "best.zip").exists()  # without evaluations the run's policy.zip is the one shipped
    _truncate(run / "policy.zip", 4000)
    try:
        r = run_cli("agents", "ship", str(run), "--name", "broken-faults-test")
        _one_error_line(r, f"policy {run / 'policy.zip'}: not a readable PPO model", str(tmp_path))
        assert not (AGENTS_DIR / "broken-faults-test").exists()
    finally:  # where the check is missing, the damaged policy was shipped into the package: take it out again
        shutil.rmtree(AGENTS_DIR / "broken-faults-test", ignore_errors=True)
