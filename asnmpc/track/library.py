"""Finding tracks by name (built-in and user-imported) or by path, and importing into the user folder."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from asnmpc.errors import UserError
from asnmpc.paths import BUILTIN_TRACKS_DIR
from asnmpc.track.importers import import_tum_control, import_tumftm_csv
from asnmpc.track.generator import random_layout
from asnmpc.track.store import layout_track, load_track_file, make_track, save_layout_track, save_points_track
from asnmpc.track.track import Track
from asnmpc.vehicle.ggv import Ggv

SUFFIX = ".yaml"


class TrackLibrary:
    """Built-in tracks from ``tracks/`` and imported ones from ``user_dir``; a built-in name wins a clash."""

    def __init__(self, user_dir: Path, builtin_dir: Path = BUILTIN_TRACKS_DIR) -> None:
        self.user_dir = Path(user_dir)
        self.builtin_dir = Path(builtin_dir)

    def names(self) -> dict[str, Path]:
        """Known track names mapped to their files; built-in names shadow imported ones."""
        found: dict[str, Path] = {}
        for folder in (self.user_dir, self.builtin_dir):
            if folder.is_dir():
                found.update({p.stem: p for p in sorted(folder.glob(f"*{SUFFIX}"))})
        return dict(sorted(found.items()))

    def resolve(self, name_or_path: str) -> Path:
        """The file for a track name, or the path itself when it names an existing file."""
        p = Path(name_or_path)
        if p.suffix and (p.is_file() or "/" in name_or_path):
            if not p.is_file():
                raise UserError(f"track file {p}: not found")
            return p
        known = self.names()
        if name_or_path not in known:
            raise UserError(f"unknown track '{name_or_path}' (known: {', '.join(known) or 'none'}; or give a file path)")
        return known[name_or_path]

    def load(self, name_or_path: str, ggv: Ggv, v_top: float | None = None) -> Track:
        """Load a track by name or path: project YAML, TUMFTM CSV or TUM-CONTROL track JSON."""
        path = self.resolve(name_or_path)
        if path.suffix == ".csv":
            return make_track(path.stem, import_tumftm_csv(path), ggv, v_top, source=str(path))
        if path.suffix == ".json":
            return make_track(path.stem, import_tum_control(path), ggv, v_top, source=str(path))
        return load_track_file(path, ggv, v_top)

    def generate(self, name: str, seed: int, ggv: Ggv, overwrite: bool = False) -> Path:
        """A random layout (``track.generator``) drawn from ``seed``, stored as ``user_dir/NAME.yaml``."""
        doc = random_layout(np.random.default_rng(seed), name)
        doc["description"] += f", drawn from seed {seed}"
        dest = self._destination(name, overwrite)
        layout_track(doc, ggv)  # validate before writing
        save_layout_track(dest, doc)
        return dest

    def _destination(self, name: str, overwrite: bool) -> Path:
        """The user-folder file for a new track ``name``: a valid name, no built-in's, free unless ``overwrite``."""
        _check_name(name)
        if (self.builtin_dir / f"{name}{SUFFIX}").exists():
            raise UserError(f"track name '{name}' is a built-in track; choose another --name")
        dest = self.user_dir / f"{name}{SUFFIX}"
        if dest.exists() and not overwrite:
            raise UserError(f"track '{name}' exists already at {dest} (use --overwrite)")
        return dest

    def import_file(self, src: Path, name: str, ggv: Ggv, raceline: Path | None = None, overwrite: bool = False,
                    out: Path | None = None, description: str | None = None) -> Path:
        """Convert an external file into the project format under ``user_dir/NAME.yaml`` (or ``out``); nothing is
        written on error."""
        if out is None:
            self._destination(name, True)
        else:
            _check_name(name)
        src = Path(src)
        if src.suffix == ".csv":
            if raceline is not None:
                raise UserError("--raceline applies to TUM-CONTROL JSON tracks only")
            arrays = import_tumftm_csv(src)
        elif src.suffix == ".json":
            arrays = import_tum_control(src, raceline)
        else:
            raise UserError(f"{src}: unknown track format '{src.suffix}' (expected .json TUM-CONTROL or .csv TUMFTM)")
        dest = self._destination(name, overwrite) if out is None else Path(out)
        if out is not None and dest.exists() and not overwrite:
            raise UserError(f"--out {dest}: exists already (use --overwrite)")
        make_track(name, arrays, ggv, None)  # validate before writing
        if description is None:
            description = f"Imported from {src.name}" + (f" with race line {raceline.name}" if raceline else "")
        save_points_track(dest, name, arrays, description)
        return dest


def _check_name(name: str) -> None:
    """A track name is letters, digits, '-' and '_'."""
    if not name or not name.replace("_", "").replace("-", "").isalnum():
        raise UserError(f"track name '{name}': use letters, digits, '-' and '_' only")
