"""Where the project's folders are: shipped configs and tracks, the user's tracks, caches and runs.

In a checkout (an editable install) ``conf/`` and ``tracks/`` sit at the top of the repository; an
installed wheel carries them inside the package as ``asnmpc/conf`` and ``asnmpc/tracks``.
"""

from __future__ import annotations

import os
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent
_INSTALLED = (PACKAGE_DIR / "conf").is_dir()
# The checkout's root, or None for an installed wheel (no git revision, runs go to the working folder).
REPO_ROOT: Path | None = None if _INSTALLED else PACKAGE_DIR.parent
CONF_DIR = PACKAGE_DIR / "conf" if _INSTALLED else PACKAGE_DIR.parent / "conf"
BUILTIN_TRACKS_DIR = PACKAGE_DIR / "tracks" if _INSTALLED else PACKAGE_DIR.parent / "tracks"


def group_options(group: str) -> list[str]:
    """The options of a config group: the names of ``conf/<group>/*.yaml``, sorted."""
    return sorted(p.stem for p in (CONF_DIR / group).glob("*.yaml"))


def runs_home() -> Path:
    """Default runs folder: ``runs/`` in the checkout, else ``runs/`` in the working folder."""
    return (REPO_ROOT if REPO_ROOT is not None else Path.cwd()) / "runs"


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
