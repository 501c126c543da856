"""A wheel built from the checkout runs without it: configs, tracks and agents travel in the package."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def test_a_wheel_install_runs_outside_the_checkout(tmp_path):
    wheels = tmp_path / "wheels"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation", str(REPO), "-w", str(wheels)],
                   check=True, capture_output=True, timeout=300)
    (wheel,) = wheels.glob("asnmpc-*.whl")
    venv = tmp_path / "venv"
    # The dependencies come from the site-packages of the interpreter that runs the suite (a venv's too, which
    # `venv --system-site-packages` would skip for its base interpreter's); asnmpc itself only from the wheel.
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    py = venv / "bin" / "python"
    (venv_site,) = (venv / "lib").glob("python*/site-packages")
    (venv_site / "suite.pth").write_text("\n".join(p for p in sys.path if p.endswith("-packages")) + "\n")
    subprocess.run([str(py), "-m", "pip", "install", "-q", "--no-deps", "--no-index", "--ignore-installed", "--prefix", str(venv), str(wheel)],
                   check=True, capture_output=True, timeout=300)
    work = tmp_path / "work"
    work.mkdir()
    env = {"PATH": f"{venv / 'bin'}:/usr/bin:/bin", "HOME": str(tmp_path), "ASNMPC_HOME": str(tmp_path / "data"), "ASNMPC_CACHE": str(tmp_path / "cache")}
    where = subprocess.run([str(py), "-c", "import asnmpc.paths as p; print(p.CONF_DIR)"], cwd=work, env=env, capture_output=True, text=True, timeout=120)
    assert where.returncode == 0, where.stderr
    assert Path(where.stdout.strip()).is_relative_to(venv), where.stdout
    listing = subprocess.run([str(venv / "bin" / "asnmpc"), "tracks", "list"], cwd=work, env=env, capture_output=True, text=True, timeout=120)
    assert listing.returncode == 0, listing.stderr
    assert all(name in listing.stdout for name in ("monteblanco", "modena", "lvms"))
    real = subprocess.run([str(venv / "bin" / "asnmpc"), "tracks", "show", "monteblanco"], cwd=work, env=env, capture_output=True, text=True,
                          timeout=120)
    assert real.returncode == 0 and "2377" in real.stdout, real.stdout + real.stderr  # the real line, not the synthetic 2021 m
    notice = subprocess.run([str(py), "-c", "import asnmpc.paths as p; print((p.BUILTIN_TRACKS_DIR / 'NOTICE.md').read_text())"], cwd=work,
                            env=env, capture_output=True, text=True, timeout=120)
    assert notice.returncode == 0 and "TUM-CONTROL" in notice.stdout and "LGPL-3.0" in notice.stdout, notice.stderr
    run = subprocess.run([str(venv / "bin" / "asnmpc"), "simulate", "--track", "oval", "sim.duration_s=1"], cwd=work, env=env,
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    (folder,) = (work / "runs" / "simulate").iterdir()
    assert (folder / "summary.json").is_file() and (folder / "config.yaml").is_file()
