"""Vehicle layer: parameters, acceleration limits (ggv) and the casadi single-track model."""

from asnmpc.vehicle.ggv import Ggv
from asnmpc.vehicle.model import INPUT_NAMES, NU, NX, STATE_NAMES, ode, rk4_step, step_function
from asnmpc.vehicle.params import Tyre, VehicleParams

__all__ = ["Ggv", "NU", "NX", "STATE_NAMES", "INPUT_NAMES", "ode", "rk4_step", "step_function", "Tyre", "VehicleParams"]
