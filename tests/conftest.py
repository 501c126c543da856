"""Shared fixtures: the shared real track data and isolated user folders."""

from __future__ import annotations

from pathlib import Path

import pytest

from asnmpc.vehicle.ggv import Ggv
from asnmpc.vehicle.params import VehicleParams

SHARED = Path(__file__).resolve().parent.parent.parent / "shared" / "tracks" / "tum-control"


@pytest.fixture(autouse=True)
def _isolated_home(tmp_path_factory, monkeypatch):
    """Keep user tracks and caches of every test out of the real home folder."""
    home = tmp_path_factory.mktemp("asnmpc-home")
    monkeypatch.setenv("ASNMPC_HOME", str(home / "data"))
    cache = tmp_path_factory.getbasetemp() / "asnmpc-cache"
    monkeypatch.setenv("ASNMPC_CACHE", str(cache))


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
