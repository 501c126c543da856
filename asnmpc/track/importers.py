"""Importers for external track data: TUM-CONTROL JSON and the TUMFTM racetrack-database CSV.

Each returns the project's per-point arrays (race line x, y and widths, optionally v) and checks
its input: a bad file is one ``UserError`` naming the file and the problem.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from asnmpc.errors import UserError
from asnmpc.track.track import validate_arrays

Arrays = dict[str, np.ndarray]


def _read_json(path: Path) -> dict:
    try:
        data = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise UserError(f"{path}: file not found") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise UserError(f"{path}: not valid JSON ({e})") from None
    if not isinstance(data, dict):
        raise UserError(f"{path}: expected a JSON object with named arrays")
    return data


def _arrays(path: Path, data: dict, keys: tuple[str, ...]) -> Arrays:
    missing = [k for k in keys if k not in data]
    if missing:
        raise UserError(f"{path}: missing keys {', '.join(missing)} (expected {', '.join(keys)})")
    out = {}
    for k in keys:
        try:
            out[k] = np.asarray(data[k], dtype=float).ravel()
        except (TypeError, ValueError):
            raise UserError(f"{path}: '{k}' must be an array of numbers") from None
    return out


def drop_closing_duplicate(path: Path, x: np.ndarray, y: np.ndarray, *others: np.ndarray) -> list[np.ndarray]:
    """Remove a last point that repeats the first; reject a loop whose ends are far apart."""
    step = np.median(np.hypot(np.diff(x), np.diff(y)))
    gap = float(np.hypot(x[-1] - x[0], y[-1] - y[0]))
    arrays = [x, y, *others]
    if gap < 1e-3 * max(step, 1e-9):
        arrays = [a[:-1] for a in arrays]
    elif gap > 5.0 * step:
        raise UserError(f"{path}: unclosed loop: the last point is {gap:.1f} m from the first (point spacing {step:.1f} m)")
    return arrays


def widths_to_borders(line_x: np.ndarray, line_y: np.ndarray, border_a: np.ndarray, border_b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distances (m) from each line point to the border on its left and on its right.

    The borders, (n, 2) polylines, are densified to 0.25 m so that the nearest sample is close to the
    perpendicular foot; which border lies left is decided by the sign of the cross product with the
    line's tangent.
    """
    tx = np.roll(line_x, -1) - np.roll(line_x, 1)
    ty = np.roll(line_y, -1) - np.roll(line_y, 1)
    out = []
    for border in (border_a, border_b):
        dense = _densify(border, 0.25)
        dist, j = cKDTree(dense).query(np.column_stack([line_x, line_y]))
        side = np.sign(tx * (dense[j, 1] - line_y) - ty * (dense[j, 0] - line_x))
        out.append((dist, side))
    (da, sa), (db, sb) = out
    a_left = np.median(sa) > 0
    if a_left == (np.median(sb) > 0):
        raise UserError("borders: both borders lie on the same side of the line")
    return (da, db) if a_left else (db, da)


def _densify(poly: np.ndarray, step: float) -> np.ndarray:
    closed = np.vstack([poly, poly[:1]])
    seg = np.hypot(*np.diff(closed, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    q = np.arange(0.0, s[-1], step)
    return np.column_stack([np.interp(q, s, closed[:, 0]), np.interp(q, s, closed[:, 1])])


def import_tum_control(track_file: Path, raceline_file: Path | None = None) -> Arrays:
    """TUM-CONTROL ``track_*.json`` (X, Y, X_i, Y_i, X_o, Y_o) and optionally ``reftraj_*.json`` (pos_x, pos_y, ref_v)."""
    data = _read_json(track_file)
    c = _arrays(track_file, data, ("X", "Y", "X_i", "Y_i", "X_o", "Y_o"))
    validate_arrays(str(track_file), X=c["X"], Y=c["Y"])
    validate_arrays(str(track_file), X_i=c["X_i"], Y_i=c["Y_i"], X_o=c["X_o"], Y_o=c["Y_o"])
    inner = np.column_stack([c["X_i"], c["Y_i"]])
    outer = np.column_stack([c["X_o"], c["Y_o"]])
    if raceline_file is None:
        x, y = drop_closing_duplicate(track_file, c["X"], c["Y"])
        v = None
    else:
        r = _arrays(raceline_file, _read_json(raceline_file), ("pos_x", "pos_y", "ref_v"))
        validate_arrays(str(raceline_file), pos_x=r["pos_x"], pos_y=r["pos_y"], ref_v=r["ref_v"])
        x, y, v = drop_closing_duplicate(raceline_file, r["pos_x"], r["pos_y"], r["ref_v"])
        if np.any(v <= 0):
            raise UserError(f"{raceline_file}: 'ref_v' must be positive")
    w_left, w_right = widths_to_borders(x, y, inner, outer)
    out = {"x": x, "y": y, "w_left": w_left, "w_right": w_right}
    if v is not None:
        out["v"] = v
    return out


def import_tumftm_csv(path: Path) -> Arrays:
    """TUMFTM racetrack-database CSV: columns x_m, y_m, w_tr_right_m, w_tr_left_m (header may start with '#')."""
    try:
        lines = [ln for ln in Path(path).read_text().splitlines() if ln.strip()]
    except FileNotFoundError:
        raise UserError(f"{path}: file not found") from None
    if not lines:
        raise UserError(f"{path}: empty file")
    header = [h.strip() for h in lines[0].lstrip("#").split(",")]
    expected = ["x_m", "y_m", "w_tr_right_m", "w_tr_left_m"]
    if header[:4] != expected:
        raise UserError(f"{path}: header {header} does not start with the columns {expected}")
    try:
        rows = np.array([[float(v) for v in ln.split(",")[:4]] for ln in lines[1:]], dtype=float)
    except ValueError as e:
        raise UserError(f"{path}: a row is not four numbers ({e})") from None
    if rows.ndim != 2 or rows.shape[0] == 0:
        raise UserError(f"{path}: no data rows")
    x, y, w_right, w_left = rows.T
    validate_arrays(str(path), x_m=x, y_m=y, w_tr_right_m=w_right, w_tr_left_m=w_left)
    x, y, w_right, w_left = drop_closing_duplicate(path, x, y, w_right, w_left)
    return {"x": x, "y": y, "w_left": w_left, "w_right": w_right}
