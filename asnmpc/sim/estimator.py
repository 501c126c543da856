"""State estimate fed to the controller: per-state moving averages of the noisy measurements.

The authors' loop smooths each measured state over its last n measurements before every solve (n = 1
for x and y, 4 for yaw and steering angle, 2 for v_lon, v_lat and a, 3 for yaw rate). Averaging n
independent noisy samples divides the noise's standard deviation by sqrt(n), at the price of a lag of
(n - 1) / 2 steps. A window of 1 everywhere is the raw measurement.
"""

from __future__ import annotations

import ctypes
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from asnmpc.errors import UserError
from asnmpc.native import NativeBuild
from asnmpc.snapshot import Stateful
from asnmpc.vehicle.model import NX, STATE_NAMES

# Windows (measurements) of the authors' loop, by state name.
PAPER_WINDOWS = {"x_pos": 1, "y_pos": 1, "psi": 4, "v_lon": 2, "v_lat": 2, "psi_dot": 3, "delta_f": 4, "a": 2}
_PSI = STATE_NAMES.index("psi")
SOURCE = Path(__file__).with_name("estimator.c")


def window_lengths(windows: Mapping[str, int]) -> np.ndarray:
    """Per-state window lengths (NX,) from a mapping state name -> n >= 1; states not named get 1."""
    unknown = set(windows) - set(STATE_NAMES)
    if unknown:
        raise UserError(f"sim.estimate_window: unknown states {sorted(unknown)} (expected some of {', '.join(STATE_NAMES)})")
    n = np.ones(NX, dtype=int)
    for name, val in windows.items():
        if isinstance(val, bool) or int(val) != val or val < 1:
            raise UserError(f"sim.estimate_window.{name}: expected a whole number of measurements >= 1, got {val}")
        n[STATE_NAMES.index(name)] = int(val)
    return n


def wrap_angle(a: np.ndarray | float) -> np.ndarray | float:
    """An angle (rad) or a difference of headings wrapped to [-pi, pi)."""
    return (a + np.pi) % (2 * np.pi) - np.pi


class MovingAverage(Stateful):
    """Moving average of the last ``n_i`` measurements of each state i (fewer right after ``reset``).

    The yaw is averaged as offsets from the newest measurement wrapped to [-pi, pi), so a window that
    straddles a 2 pi jump of a wrapped heading still averages correctly. With ``native`` the update runs in
    compiled C (``estimator.c``, numpy's estimate bit for bit), else in numpy. Its state: the measurements held.
    """

    STATE = ("_buf", "_count")

    def __init__(self, windows: Mapping[str, int], native: NativeBuild | None = None) -> None:
        self.n = window_lengths(windows)
        depth = int(self.n.max())
        self._buf = np.zeros((depth, NX))
        # Indexed by the count of measurements taken so far (1..depth; 0 is not used): how many each state
        # averages, and which rows of the buffer.
        self._used = [np.minimum(self.n, c) for c in range(depth + 1)]
        self._rows = [np.arange(depth)[:, None] < used[None, :] for used in self._used]
        self._count = 0
        lib = native.source(SOURCE) if native is not None else None
        self._c = None
        if lib is not None:
            fn = ctypes.CDLL(str(lib)).asnmpc_moving_average
            fn.restype = None
            self._z, self._est = np.zeros(NX), np.zeros(NX)
            self._used_c = [np.ascontiguousarray(u, dtype=np.int32) for u in self._used]
            c = ctypes.c_void_p
            args = (c(self._buf.ctypes.data), ctypes.c_int(depth), ctypes.c_int(NX))
            tail = (ctypes.c_int(_PSI), c(self._z.ctypes.data), c(self._est.ctypes.data))
            self._c = (fn, [(*args, c(u.ctypes.data), *tail) for u in self._used_c])

    @property
    def mode(self) -> str:
        return "compiled" if self._c is not None else "interpreted"

    def reset(self) -> None:
        self._count = 0

    def update(self, z: np.ndarray) -> np.ndarray:
        """Take the measurement ``z`` (NX,) and return the estimate (NX,)."""
        if self._c is not None:
            self._count = min(self._count + 1, len(self._buf))
            fn, args = self._c
            self._z[:] = z
            fn(*args[self._count])
            return self._est.copy()
        buf = self._buf
        buf[1:] = buf[:-1]  # newest first
        buf[0] = z
        self._count = min(self._count + 1, len(buf))
        rel = buf - z
        rel[:, _PSI] = wrap_angle(rel[:, _PSI])
        return z + np.where(self._rows[self._count], rel, 0.0).sum(axis=0) / self._used[self._count]
