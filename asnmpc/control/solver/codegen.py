"""Generate C for a casadi Function, compile it with the system compiler once, cache the library.

The cache key hashes the serialised function, the compiler flags and the casadi version. A library is
compiled into a temporary file beside its final name and renamed into place, so two processes that
build at once both end with a whole library. Without a compiler the same function runs interpreted
(same results, slower), and a warning says so once.
"""

from __future__ import annotations

import hashlib
import logging
import os
import platform
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

log = logging.getLogger(__name__)
_WARNED: set[str] = set()


def cache_key(f: ca.Function, flags: list[str]) -> str:
    h = hashlib.sha256()
    h.update(f.serialize().encode())
    h.update(" ".join(flags).encode())
    h.update(ca.__version__.encode())
    if any("native" in x for x in flags):
        h.update(platform.processor().encode() + platform.machine().encode())
    return h.hexdigest()[:16]


def compiler() -> str | None:
    cc = os.environ.get("CC", "gcc")
    return shutil.which(cc)


def compiled(f: ca.Function, cache_dir: Path, flags: list[str] | None = None, enabled: bool = True) -> tuple[ca.Function, dict]:
    """The compiled ``f`` from the cache (building it at first use), or ``f`` itself as a fallback.

    Returns the function and a record: ``mode`` ("compiled", "interpreted"), ``path``, ``build_s``.
    """
    flags = list(flags if flags is not None else ["-O3"])
    if not enabled:
        return f, {"mode": "interpreted", "path": None, "build_s": 0.0}
    cc = compiler()
    if cc is None:
        _warn_once("no C compiler found (set CC): the solver runs interpreted, with the same results but slower")
        return f, {"mode": "interpreted", "path": None, "build_s": 0.0}
    cache_dir = Path(cache_dir)
    cache_dir.mkdir(parents=True, exist_ok=True)
    lib = cache_dir / f"{f.name()}_{cache_key(f, flags)}.so"
    build_s = 0.0
    if not lib.exists():
        import time

        t0 = time.perf_counter()
        try:
            _build(f, lib, cc, flags)
        except (OSError, subprocess.SubprocessError) as e:
            _warn_once(f"compiling {f.name()} failed ({e}): the solver runs interpreted")
            return f, {"mode": "interpreted", "path": None, "build_s": 0.0}
        build_s = time.perf_counter() - t0
    return ca.external(f.name(), str(lib)), {"mode": "compiled", "path": str(lib), "build_s": build_s}


def _build(f: ca.Function, lib: Path, cc: str, flags: list[str]) -> None:
    with tempfile.TemporaryDirectory(dir=lib.parent, prefix=".build-") as tmp:
        src = f"{f.name()}.c"
        cg = ca.CodeGenerator(src, {"with_header": False})
        cg.add(f)
        cg.generate(tmp + os.sep)
        out = Path(tmp) / lib.name
        subprocess.run([cc, *flags, "-fPIC", "-shared", src, "-o", out.name, "-lm"], cwd=tmp, check=True, capture_output=True, timeout=1800)
        os.replace(out, lib)


def _warn_once(msg: str) -> None:
    if msg not in _WARNED:
        _WARNED.add(msg)
        log.warning(msg)
