"""Native code: compile a C source, or the C that casadi generates for a Function, with the system compiler once,
and cache the shared library.

The cache key hashes the source (or the serialised function and the casadi version), the compiler flags and, for
``-march=native``, the CPU; a function that calls compiled externals (``control.solver.batch``) links their cached
object files, and its key names them. A library is compiled into a temporary file beside its final name and
renamed into place, so two processes that build at once both end with a whole library; its SHA-256 digest is written
beside it (``.sha256``), and a cached library that does not match its digest (truncated, replaced) is built again,
never loaded. Without a compiler (or
with compilation off) the caller runs its interpreted fallback (same results, slower); a warning says so once.
``NativeBuild`` carries the cache, the flags and the switch to the parts of the closed loop that compile.
"""

from __future__ import annotations

import hashlib
import logging
import os
import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca

from asnmpc.atomic import write_text_atomic
from asnmpc.host import cpu_identity

log = logging.getLogger(__name__)
_WARNED: set[str] = set()


def _native_cpu(flags: list[str]) -> str:
    """With ``-march=native`` the code is for this CPU's instruction set: its model and flags join the cache
    key, so that another CPU builds its own (empty for portable flags)."""
    return cpu_identity() if any("native" in x for x in flags) else ""


def compiler() -> str | None:
    cc = os.environ.get("CC", "gcc")
    return shutil.which(cc)


def compiled_source(source: Path, cache_dir: Path, flags: list[str], enabled: bool = True) -> Path | None:
    """The shared library built from the C file ``source`` (cached like ``compiled``), or None where it
    cannot be built (no compiler, compilation disabled or failed): the caller falls back to numpy."""
    return compiled_text(Path(source).stem, Path(source).read_text(), cache_dir, flags, enabled)


def compiled_text(name: str, text: str, cache_dir: Path, flags: list[str], enabled: bool = True, keep_object: bool = False) -> Path | None:
    """``compiled_source`` of the C text ``text``, written as ``name``.c. With ``keep_object`` its object file stays
    beside the library (``object_file``), for ``compiled`` to link into another one without compiling it again."""
    key = hashlib.sha256((text + " ".join(flags) + _native_cpu(flags)).encode()).hexdigest()[:16]

    def write(tmp: Path) -> list[str]:
        (tmp / f"{name}.c").write_text(text)
        return [f"{name}.c"]

    return _library(name, key, write, cache_dir, flags, enabled, keep_object)[0]


def object_file(lib: Path) -> Path:
    """The object file that ``compiled_text`` kept beside the library ``lib``."""
    return Path(lib).with_suffix(".o")


def _library(name: str, key: str, write_sources, cache_dir: Path, flags: list[str], enabled: bool,
             keep_object: bool = False) -> tuple[Path | None, float]:
    """(path of the cached library, seconds spent building it now), or (None, 0) to run interpreted; with
    ``keep_object`` the (single) source's object file is cached beside it."""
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
    if not intact(lib) or (keep_object and not object_file(lib).exists()):
        t0 = time.perf_counter()
        try:
            _build(write_sources, lib, cc, flags, keep_object)
        except (OSError, subprocess.SubprocessError) as e:
            _warn_once(f"compiling {name} failed ({e}): the solver runs interpreted")
            return None, 0.0
        build_s = time.perf_counter() - t0
    return lib, build_s


def _seal(lib: Path) -> Path:
    return lib.with_suffix(".sha256")


def _digest(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def intact(lib: Path) -> bool:
    """Whether the cached library ``lib`` is the one built here: its digest is the one written beside it at build time
    (a truncated or replaced file, or one cached without a digest, is not)."""
    seal = _seal(lib)
    return lib.is_file() and seal.is_file() and seal.read_text().strip() == _digest(lib)


def _build(write_sources, lib: Path, cc: str, flags: list[str], keep_object: bool = False) -> None:
    with tempfile.TemporaryDirectory(dir=lib.parent, prefix=".build-") as tmp:
        sources = write_sources(Path(tmp))
        out = Path(tmp) / lib.name
        run = {"cwd": tmp, "check": True, "capture_output": True, "timeout": 1800}
        if keep_object:
            obj = out.with_suffix(".o")
            subprocess.run([cc, *flags, "-fPIC", "-c", *sources, "-o", obj.name], **run)
            subprocess.run([cc, *flags, "-fPIC", "-shared", obj.name, "-o", out.name, "-lm"], **run)
            os.replace(obj, object_file(lib))
        else:
            subprocess.run([cc, *flags, "-fPIC", "-shared", *sources, "-o", out.name, "-lm"], **run)
        write_text_atomic(_seal(lib), _digest(out))  # the digest first: a library never sits beside a stale one
        os.replace(out, lib)


def _warn_once(msg: str) -> None:
    if msg not in _WARNED:
        _WARNED.add(msg)
        log.warning(msg)


def cache_key(f: ca.Function, flags: list[str]) -> str:
    return hashlib.sha256((f.serialize() + " ".join(flags) + ca.__version__ + _native_cpu(flags)).encode()).hexdigest()[:16]


def compiled(f: ca.Function, cache_dir: Path, flags: list[str] | None = None, enabled: bool = True,
             objects: list[Path] | None = None) -> tuple[ca.Function, dict]:
    """The compiled ``f`` from the cache (building it at first use), or ``f`` itself as a fallback.

    ``objects`` (compiled by ``compiled_text``) are linked into the library: the external functions that ``f``
    calls by name (``trajectory.batched_step``). Returns the function and a record: ``mode`` ("compiled",
    "interpreted"), ``path``, ``build_s``.
    """
    flags = list(flags if flags is not None else ["-O3"])
    objs = [str(o) for o in objects or []]
    key = cache_key(f, flags) if not objs else hashlib.sha256((cache_key(f, flags) + " ".join(Path(o).name for o in objs)).encode()).hexdigest()[:16]
    lib, build_s = _library(f.name(), key, lambda tmp: [_generate(f, tmp), *objs], cache_dir, flags, enabled)
    if lib is None:
        return f, {"mode": "interpreted", "path": None, "build_s": 0.0}
    return ca.external(f.name(), str(lib)), {"mode": "compiled", "path": str(lib), "build_s": build_s}


def _generate(f: ca.Function, tmp: Path) -> str:
    src = f"{f.name()}.c"
    cg = ca.CodeGenerator(src, {"with_header": False})
    cg.add(f)
    cg.generate(str(tmp) + os.sep)
    return src


@dataclass(frozen=True)
class NativeBuild:
    """Where and how the closed loop's own native code is built: its casadi functions (``function``) and C
    sources (``source``). The default flags keep IEEE arithmetic (no fast-math, no contraction into FMAs), so
    the compiled code gives its interpreted fallback's values bit for bit."""

    cache_dir: Path
    flags: list[str] = field(default_factory=lambda: ["-O3", "-ffp-contract=off"])
    enabled: bool = True

    def function(self, f: ca.Function) -> ca.Function:
        """``f`` compiled (or ``f`` itself without a compiler)."""
        return compiled(f, self.cache_dir, self.flags, self.enabled)[0]

    def source(self, path: Path) -> Path | None:
        """The library of the C file ``path``, or None: the caller's fallback runs."""
        return compiled_source(path, self.cache_dir, self.flags, self.enabled)
