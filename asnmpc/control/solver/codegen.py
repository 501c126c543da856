"""Generate C for a casadi Function (or take a C source of the package), compile it with the system
compiler once, cache the library.

The cache key hashes the serialised function (or the source), the compiler flags and the casadi version. A library is
compiled into a temporary file beside its final name and renamed into place, so two processes that
build at once both end with a whole library. Without a compiler the same function runs interpreted
(same results, slower), and a warning says so once.
"""

from __future__ import annotations

import hashlib
import logging
import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import casadi as ca

from asnmpc.host import cpu_identity

log = logging.getLogger(__name__)
_WARNED: set[str] = set()


def cache_key(f: ca.Function, flags: list[str]) -> str:
    return hashlib.sha256((f.serialize() + " ".join(flags) + ca.__version__ + _native_cpu(flags)).encode()).hexdigest()[:16]


def _native_cpu(flags: list[str]) -> str:
    """With ``-march=native`` the code is for this CPU's instruction set: its model and flags join the cache
    key, so that another CPU builds its own (empty for portable flags)."""
    return cpu_identity() if any("native" in x for x in flags) else ""


def compiler() -> str | None:
    cc = os.environ.get("CC", "gcc")
    return shutil.which(cc)


def compiled(f: ca.Function, cache_dir: Path, flags: list[str] | None = None, enabled: bool = True) -> tuple[ca.Function, dict]:
    """The compiled ``f`` from the cache (building it at first use), or ``f`` itself as a fallback.

    Returns the function and a record: ``mode`` ("compiled", "interpreted"), ``path``, ``build_s``.
    """
    flags = list(flags if flags is not None else ["-O3"])
    lib, build_s = _library(f.name(), cache_key(f, flags), lambda tmp: _generate(f, tmp), cache_dir, flags, enabled)
    if lib is None:
        return f, {"mode": "interpreted", "path": None, "build_s": 0.0}
    return ca.external(f.name(), str(lib)), {"mode": "compiled", "path": str(lib), "build_s": build_s}


def compiled_source(source: Path, cache_dir: Path, flags: list[str], enabled: bool = True) -> Path | None:
    """The shared library built from the C file ``source`` (cached like ``compiled``), or None where it
    cannot be built (no compiler, compilation disabled or failed): the caller falls back to numpy."""
    text = Path(source).read_text()
    key = hashlib.sha256((text + " ".join(flags) + _native_cpu(flags)).encode()).hexdigest()[:16]

    def write(tmp: Path) -> str:
        (tmp / Path(source).name).write_text(text)
        return Path(source).name

    return _library(Path(source).stem, key, write, cache_dir, flags, enabled)[0]


def _library(name: str, key: str, write_source, cache_dir: Path, flags: list[str], enabled: bool) -> tuple[Path | None, float]:
    """(path of the cached library, seconds spent building it now), or (None, 0) to run interpreted."""
    if not enabled:
        return None, 0.0
    cc = compiler()
    if cc is None:
        _warn_once("no C compiler found (set CC): the solver runs interpreted, with the same results but slower")
        return None, 0.0
    cache_dir = Path(cache_dir)
    cache_dir.mkdir(parents=True, exist_ok=True)
    lib = cache_dir / f"{name}_{key}.so"
    build_s = 0.0
    if not lib.exists():
        t0 = time.perf_counter()
        try:
            _build(write_source, lib, cc, flags)
        except (OSError, subprocess.SubprocessError) as e:
            _warn_once(f"compiling {name} failed ({e}): the solver runs interpreted")
            return None, 0.0
        build_s = time.perf_counter() - t0
    return lib, build_s


def _generate(f: ca.Function, tmp: Path) -> str:
    src = f"{f.name()}.c"
    cg = ca.CodeGenerator(src, {"with_header": False})
    cg.add(f)
    cg.generate(str(tmp) + os.sep)
    return src


def _build(write_source, lib: Path, cc: str, flags: list[str]) -> None:
    with tempfile.TemporaryDirectory(dir=lib.parent, prefix=".build-") as tmp:
        src = write_source(Path(tmp))
        out = Path(tmp) / lib.name
        subprocess.run([cc, *flags, "-fPIC", "-shared", src, "-o", out.name, "-lm"], cwd=tmp, check=True, capture_output=True, timeout=1800)
        os.replace(out, lib)


def _warn_once(msg: str) -> None:
    if msg not in _WARNED:
        _WARNED.add(msg)
        log.warning(msg)
