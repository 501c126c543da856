"""The project's own track format (YAML), its loader and writer, and turning arrays into a ``Track``.

A file holds ``name``, ``description``, optionally ``v_top_mps``, and either ``layout`` (straights and
arcs, see ``layout.build_layout``) or ``points`` (``x``, ``y``, ``w_left``, ``w_right``, optional ``v``).
Without ``v`` the reference speed comes from a forward-backward pass under the vehicle's ggv.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import yaml

from asnmpc.atomic import write_text_atomic
from asnmpc.errors import UserError
from asnmpc.track.layout import build_layout
from asnmpc.track.speed_profile import speed_profile
from asnmpc.track.track import Track, validate_arrays
from asnmpc.vehicle.ggv import Ggv

FORMAT = "asnmpc-track/1"
DEFAULT_V_TOP = 37.5


def make_track(name: str, arrays: dict[str, np.ndarray], ggv: Ggv, v_top: float | None, description: str = "", source: str = "") -> Track:
    """Build a ``Track`` from per-point arrays, computing the speed profile when ``v`` is absent.

    ``v_top`` (m/s) caps a computed profile; a given ``v`` is capped by it only when set explicitly.
    """
    x, y = np.asarray(arrays["x"], float), np.asarray(arrays["y"], float)
    w_left, w_right = np.asarray(arrays["w_left"], float), np.asarray(arrays["w_right"], float)
    validate_arrays(name, x=x, y=y, w_left=w_left, w_right=w_right)
    if "v" in arrays and arrays["v"] is not None:
        v = np.asarray(arrays["v"], float)
        validate_arrays(name, x=x, v=v)
        if v_top is not None:
            v = np.minimum(v, v_top)
    else:
        shape = Track(name, x, y, np.ones_like(x), w_left, w_right)
        v = speed_profile(shape.ds, shape.kappa, ggv, DEFAULT_V_TOP if v_top is None else v_top)
    return Track(name, x, y, v, w_left, w_right, description=description, source=source)


def layout_track(doc: dict[str, Any], ggv: Ggv) -> Track:
    """The track of a layout mapping (``name``, ``layout``, optional ``v_top_mps`` and ``description``),
    such as ``track.generator.random_layout`` draws."""
    name = str(doc["name"])
    top = doc.get("v_top_mps")
    return make_track(name, build_layout(name, doc["layout"]), ggv, None if top is None else float(top), str(doc.get("description", "")))


def read_track_file(path: Path) -> dict[str, Any]:
    """Parse a project track file into its mapping, with a clear error for malformed YAML."""
    try:
        data = yaml.safe_load(Path(path).read_text())
    except FileNotFoundError:
        raise UserError(f"{path}: file not found") from None
    except yaml.YAMLError as e:
        raise UserError(f"{path}: not valid YAML ({str(e).splitlines()[0]})") from None
    if not isinstance(data, dict):
        raise UserError(f"{path}: expected a mapping with 'name' and 'layout' or 'points'")
    return data


def load_track_file(path: Path, ggv: Ggv, v_top: float | None = None) -> Track:
    """Load a project track file; ``v_top`` (m/s) overrides the file's ``v_top_mps``."""
    data = read_track_file(path)
    name = str(data.get("name", Path(path).stem))
    top = v_top if v_top is not None else data.get("v_top_mps")
    try:
        if "layout" in data:
            arrays = build_layout(name, data["layout"])
        elif "points" in data:
            pts = data["points"]
            if not isinstance(pts, dict):
                raise UserError(f"track '{name}': 'points' must be a mapping of arrays")
            missing = [k for k in ("x", "y", "w_left", "w_right") if k not in pts]
            if missing:
                raise UserError(f"track '{name}': points miss keys {', '.join(missing)} (expected x, y, w_left, w_right, optional v)")
            arrays = {k: np.asarray(pts[k], dtype=float) for k in ("x", "y", "w_left", "w_right", "v") if k in pts}
        else:
            raise UserError(f"track '{name}': expected a 'layout' or a 'points' section")
        return make_track(name, arrays, ggv, None if top is None else float(top), str(data.get("description", "")), str(path))
    except UserError as e:
        raise UserError(f"{path}: {e}") from None
    except (TypeError, ValueError) as e:
        raise UserError(f"{path}: malformed track data ({e})") from None


def save_layout_track(path: Path, doc: dict[str, Any]) -> None:
    """Write a layout mapping (``name``, ``description``, ``v_top_mps``, ``layout``) as a project track file (atomically)."""
    write_text_atomic(path, yaml.safe_dump({"format": FORMAT, **doc}, sort_keys=False, default_flow_style=None, width=10_000))


def save_points_track(path: Path, name: str, arrays: dict[str, np.ndarray], description: str) -> None:
    """Write per-point arrays as a project track file (atomically)."""
    pts = {k: [round(float(v), 4) for v in arrays[k]] for k in ("x", "y", "w_left", "w_right", "v") if k in arrays}
    doc = {"format": FORMAT, "name": name, "description": description, "points": pts}
    write_text_atomic(path, yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=10_000))
