"""Shared fixtures: the shared real track data and isolated user folders."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from cli_run import QUICK_ABLATE, run_cli

from asnmpc.vehicle.ggv import Ggv
from asnmpc.vehicle.params import VehicleParams

SHARED = Path(__file__).resolve().parent.parent.parent / "shared" / "tracks" / "tum-control"


def _user_folders(tmp_path_factory) -> dict[str, str]:
    """A new folder for user tracks; the run's cache of compiled solvers, one for all of pytest-xdist's workers (each
    worker's base folder lies inside the run's; the cache writes each library atomically)."""
    home = tmp_path_factory.mktemp("asnmpc-home")
    base = tmp_path_factory.getbasetemp()
    run = base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base
    return {"ASNMPC_HOME": str(home / "data"), "ASNMPC_CACHE": str(run / "asnmpc-cache")}


@pytest.fixture(scope="session", autouse=True)
def _session_home(tmp_path_factory):
    """Keep the user folders of the session's and the modules' fixtures, which are set up before a test's own
    (``_isolated_home``), out of the real home folder too."""
    with pytest.MonkeyPatch.context() as mp:
        for key, value in _user_folders(tmp_path_factory).items():
            mp.setenv(key, value)
        yield


@pytest.fixture(autouse=True)
def _isolated_home(tmp_path_factory, monkeypatch):
    """Keep user tracks and caches of every test out of the real home folder: user tracks are the test's own."""
    for key, value in _user_folders(tmp_path_factory).items():
        monkeypatch.setenv(key, value)


@pytest.fixture(scope="session")
def quick_ablate(tmp_path_factory) -> Path:
    """The folder of one uninterrupted ``QUICK_ABLATE``, run once for the tests that read it (none may change it)."""
    root = tmp_path_factory.mktemp("quick-ablate")
    r = run_cli(*QUICK_ABLATE, f"paths.runs_dir={root}")
    assert r.returncode == 0, r.stderr
    (folder,) = (root / "ablate").iterdir()
    return folder


@pytest.fixture
def vehicle() -> VehicleParams:
    return VehicleParams()


@pytest.fixture
def ggv(vehicle) -> Ggv:
    return Ggv(vehicle.ggv)


@pytest.fixture
def shared_dir() -> Path:
    if not SHARED.is_dir():
        pytest.skip("../shared/tracks/tum-control is not beside the checkout")
    return SHARED
