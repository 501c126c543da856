"""How the controller's output reaches the plant over one simulator step.

- ``jerk``: the plant integrates the commanded jerk and steering rate (the MPC's model inputs).
- ``planned_acceleration`` (the authors' loop): the plant is commanded the longitudinal acceleration
  that the controller's plan holds one shooting interval T_s ahead, held over the step, and integrates
  the steering rate. With a piecewise-constant jerk plan that acceleration is a_0 + T_s j_0, where
  a_0 is the acceleration the controller started from. So in closed loop the acceleration moves
  T_s / dt times faster than the jerk that the MPC pays for (4 x at T_s = 0.08 s, dt = 0.02 s).
"""

from __future__ import annotations

import numpy as np

from asnmpc.errors import check_choice

ACTUATIONS = ("planned_acceleration", "jerk")
_A = 7  # index of the acceleration state


class Actuation:
    """Maps (true state, controller input, the controller's initial state) to the plant's state and input
    over the step. ``t_plan`` is the controller's shooting interval T_s (s)."""

    def __init__(self, mode: str, t_plan: float) -> None:
        check_choice("sim.actuation", mode, ACTUATIONS)
        self.mode = mode
        self.t_plan = t_plan

    def apply(self, x: np.ndarray, u: np.ndarray, x_ctrl: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(plant state at the start of the step, plant input [jerk, omega_f]) for controller input ``u``
        computed from the controller's initial state ``x_ctrl``."""
        if self.mode == "jerk":
            return x, u
        x_plant = x.copy()
        x_plant[_A] = x_ctrl[_A] + self.t_plan * u[0]
        return x_plant, np.array([0.0, u[1]])
