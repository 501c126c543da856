"""Damaged files the tool reads back: one error line, exit code 2, no traceback, nothing half-written, and no
worker left behind (the processes are found through /proc by the run's own temporary folder in their command line)."""

from __future__ import annotations

import shutil
import time
from pathlib import Path

import pytest
from cli_run import run_cli

from asnmpc.experiments.agents import AGENTS_DIR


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
    run = tmp_path / "kappa"
    shutil.copytree(AGENTS_DIR / "kappa", run)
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
    run = tmp_path / "kappa"
    shutil.copytree(AGENTS_DIR / "kappa", run)
    (run / name).write_text('{"n_envs": ')
    r = run_cli("train", "--resume", str(run), "--steps", "200000", f"paths.runs_dir={tmp_path}", timeout=180)
    _one_error_line(r, f"{run / name}: damaged, not valid JSON", str(tmp_path))


def test_a_damaged_selection_record_stops_the_started_workers(tmp_path):
    """eval.json is read after the training's workers have started: they are stopped, and the line names the file."""
    run = tmp_path / "kappa"
    shutil.copytree(AGENTS_DIR / "kappa", run)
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
    run = tmp_path / "kappa"
    shutil.copytree(AGENTS_DIR / "kappa", run)
    (run / "checkpoints" / "state.json").write_text("")
    r = run_cli("agents", "status", str(run), timeout=120)
    _one_error_line(r, f"{run / 'checkpoints' / 'state.json'}: damaged, not valid JSON", str(tmp_path))
