"""The controller interface that the closed-loop simulator drives."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from asnmpc.track.reference import ReferenceWindow

STATUSES = ("ok", "qp_failure", "nan", "infeasible")


@dataclass
class StepInfo:
    """What a controller reports for one call: ``status`` (one of STATUSES), ``solve_ms`` and any numbers."""

    status: str = "ok"
    solve_ms: float = 0.0
    values: dict[str, float] = field(default_factory=dict)


class Controller(Protocol):
    """A controller: ``reset`` before a run, then ``step`` every simulator step.

    ``horizon`` is (number of reference points, their spacing in s) that the controller wants from the
    planner. ``step`` takes the measured state (NX,) and returns the input [jerk, omega_f] and a StepInfo;
    it never raises for numerical trouble inside a run.
    """

    name: str
    horizon: tuple[int, float]

    def reset(self, x0: np.ndarray) -> None: ...

    def step(self, x_meas: np.ndarray, ref: ReferenceWindow) -> tuple[np.ndarray, StepInfo]: ...
