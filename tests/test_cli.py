"""The command line end to end: tracks, import, simulate, and one-line errors without tracebacks."""

import json
import subprocess
import sys

import pandas as pd
import pytest


def run_cli(*args, cwd=None):
    """Run ``asnmpc`` in a subprocess, as a user would."""
    return subprocess.run([sys.executable, "-m", "asnmpc.cli", *args], capture_output=True, text=True, cwd=cwd, timeout=300)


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


@pytest.mark.parametrize(
    "args, needle",
    [
        (["simulate", "--track", "nowhere"], "unknown track 'nowhere'"),
        (["simulate", "sim.nosuchkey=1"], "sim.nosuchkey"),
        (["simulate", "sim.duration_s=abc"], "could not be converted"),
        (["simulate", "--disturbance", "paper", "disturbance.sigma.v_lon=[-1,0.5]"], "below zero"),
        (["simulate", "--disturbance", "storm"], "storm"),
        (["tracks", "import", "/nonexistent/track.json", "--name", "x"], "not found"),
    ],
)
def test_user_errors_are_one_line(tmp_path, args, needle):
    r = run_cli(*args, f"paths.runs_dir={tmp_path}") if args[0] == "simulate" else run_cli(*args)
    assert r.returncode == 2
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith("error: ") and needle in lines[0]
    assert "Traceback" not in r.stderr
    assert not (tmp_path / "simulate").exists() or not any((tmp_path / "simulate").iterdir())
