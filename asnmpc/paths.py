"""Where the project's folders are: shipped configs and tracks, the user's tracks, caches and runs."""

from __future__ import annotations

import os
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent
CONF_DIR = REPO_ROOT / "conf"
BUILTIN_TRACKS_DIR = REPO_ROOT / "tracks"


def data_home() -> Path:
    """User data folder (imported tracks): $ASNMPC_HOME, else $XDG_DATA_HOME/asnmpc, else ~/.local/share/asnmpc."""
    if "ASNMPC_HOME" in os.environ:
        return Path(os.environ["ASNMPC_HOME"])
    base = os.environ.get("XDG_DATA_HOME", str(Path.home() / ".local" / "share"))
    return Path(base) / "asnmpc"


def cache_home() -> Path:
    """Cache folder (compiled solvers): $ASNMPC_CACHE, else $XDG_CACHE_HOME/asnmpc, else ~/.cache/asnmpc."""
    if "ASNMPC_CACHE" in os.environ:
        return Path(os.environ["ASNMPC_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME", str(Path.home() / ".cache"))
    return Path(base) / "asnmpc"
