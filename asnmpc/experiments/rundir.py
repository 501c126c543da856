"""Run folders: ``runs/<command>/<UTC timestamp>_<track>_<tag>/`` with config, overrides, meta and results.

A folder is assembled under a hidden ``.partial`` name and renamed into place when complete, so a run
that fails or is interrupted leaves no half-written folder behind.
"""

from __future__ import annotations

import json
import platform
import shutil
import subprocess
import sys
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path
from collections.abc import Iterator

import yaml

from asnmpc.atomic import write_text_atomic
from asnmpc.host import cpu_model
from asnmpc.paths import REPO_ROOT

PACKAGES = ("asnmpc", "casadi", "numpy", "scipy", "daqp", "pandas", "torch", "stable-baselines3", "gymnasium", "hydra-core")
# Compiled packages whose build matters for the timings: a registry wheel (``manylinux...``, generic x86-64) or
# one built on this machine (``linux_x86_64``, e.g. DAQP for this CPU, see the README's bench section).
BUILT_PACKAGES = ("daqp", "casadi")


def _git(*args: str) -> str | None:
    if REPO_ROOT is None:
        return None
    try:
        out = subprocess.run(["git", *args], cwd=REPO_ROOT, capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() if out.returncode == 0 else None


def collect_meta(seeds: dict[str, int | list[int]], command: list[str]) -> dict:
    """Provenance of a run: git revision and dirty flag, package versions, seeds, CPU and command line. The
    flag is about the code and configs: results under ``runs/`` (a committed training that goes on) leave it clear."""
    versions = {}
    for pkg in PACKAGES:
        try:
            versions[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            versions[pkg] = None
    status = _git("status", "--porcelain", "--", ".", ":(exclude)runs")
    return {
        "created_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "git_revision": _git("rev-parse", "HEAD"),
        "git_dirty": bool(status) if status is not None else None,
        "python": sys.version.split()[0],
        "versions": versions,
        "wheel_platforms": {pkg: wheel_platform(pkg) for pkg in BUILT_PACKAGES},
        "seeds": seeds,
        "cpu": cpu_model(),
        "platform": platform.platform(),
        "command": command,
    }


def wheel_platform(pkg: str) -> str | None:
    """The platform tag of the wheel ``pkg`` was installed from (its first), or None if unknown."""
    try:
        wheel = metadata.distribution(pkg).read_text("WHEEL") or ""
    except metadata.PackageNotFoundError:
        return None
    tags = [line.split(":", 1)[1].strip() for line in wheel.splitlines() if line.startswith("Tag:")]
    return tags[0].rsplit("-", 1)[-1] if tags else None


def _slug(text: str) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "-" for c in text)[:60]


@dataclass
class RunFolder:
    """``path``: where to write while the run works; ``final``: where the folder lies once complete."""

    path: Path
    final: Path


def _claim(runs_root: Path, command: str, *parts: str, partial: bool = False) -> Path:
    """Create ``runs_root/command/<UTC timestamp>_<parts>`` (a -2, -3 ... suffix if taken) and return it.

    The folder is claimed with an atomic ``mkdir``, so two processes started in the same second get
    different folders. With ``partial`` the created folder is the hidden ``.<name>.partial`` and the
    returned path the final name, which is free as well.
    """
    stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    name = "_".join(x for x in (stamp, *(_slug(p) for p in parts)) if x)
    parent = Path(runs_root) / command
    parent.mkdir(parents=True, exist_ok=True)
    i = 1
    while True:
        final = parent / (name if i == 1 else f"{name}-{i}")
        i += 1
        if final.exists():
            continue
        try:
            (final.parent / f".{final.name}.partial" if partial else final).mkdir()
        except FileExistsError:
            continue
        return final


def persistent_run_folder(runs_root: Path, command: str, *parts: str) -> Path:
    """A run folder created at once, for work that must survive interruption (training, eval, ablate)."""
    return _claim(runs_root, command, *parts)


@contextmanager
def run_folder(runs_root: Path, command: str, track: str, tag: str = "") -> Iterator[RunFolder]:
    """Yield a fresh folder to write into; on success it is renamed to its final name, on error removed."""
    final = _claim(runs_root, command, Path(track).stem, tag, partial=True)
    tmp = final.parent / f".{final.name}.partial"
    try:
        yield RunFolder(path=tmp, final=final)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    tmp.rename(final)


def write_provenance(folder: Path, config_yaml: str, overrides: list[str], meta: dict) -> None:
    """Write ``config.yaml``, ``overrides.yaml`` and ``meta.json``."""
    write_text_atomic(folder / "config.yaml", config_yaml)
    write_text_atomic(folder / "overrides.yaml", yaml.safe_dump(list(overrides)))
    write_text_atomic(folder / "meta.json", json.dumps(meta, indent=2))
