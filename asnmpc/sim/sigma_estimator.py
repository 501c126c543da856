"""Online estimate of the state-estimation noise's standard deviations from the innovations.

Each step the vehicle model predicts the new measurement from the previous one and the input the plant
was given: z_hat_k = F(z_{k-1}, u_{k-1}). With z = x + n (noise n independent across steps and states,
variances s) the innovation e_k = z_k - z_hat_k is, to first order, n_k - J_k n_{k-1} + d_k, with J_k the
step's Jacobian and d_k the model's own one-step error (0 where the model is the plant; measured with
``asnmpc bench --estimator`` on noise-free runs). Over a window of W steps in which s is constant,

    mean(e_i^2) = s_i + sum_j mean(J_ij^2) s_j + m_i^2,

so the estimate solves (I + mean(J o J)) s = mean(e^2) - m^2. The previous noise carried through J is
not negligible: it adds about 60 % to the variance of the v_lat innovation at 20 m/s, and v_lat's noise
adds 7-28 % to the yaw rate's. A window that slides over the last ``window_s`` seconds follows the
noise's re-draws: ``window_s`` after one it holds only the new noise.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from asnmpc.errors import UserError, check_choice
from asnmpc.fastcall import FastCall
from asnmpc.native import NativeBuild
from asnmpc.sim.disturbance import SIGMA_KEYS, STATE_OF
from asnmpc.sim.estimator import wrap_angle
from asnmpc.snapshot import Stateful
from asnmpc.vehicle.model import NU, NX, STATE_NAMES, step_function
from asnmpc.vehicle.params import VehicleParams

ESTIMATORS = ("none", "innovation")
_NOISY = 7  # the states the noise acts on (all but the acceleration), first in the state vector
_PSI = STATE_NAMES.index("psi")


@dataclass
class EstimatorSettings:
    """``name``: ``none`` or ``innovation``. The window of the last ``window_s`` seconds; no estimate before
    ``warmup_s`` of a run; ``model_error_std``: the model's one-step error per state name (SI units),
    subtracted from the innovations' variance."""

    name: str = "none"
    window_s: float = 4.0
    warmup_s: float = 1.0
    model_error_std: dict[str, float] = field(default_factory=dict)

    def check(self, dt: float) -> None:
        check_choice("estimator.name", self.name, ESTIMATORS)
        if not (np.isfinite(self.window_s) and self.window_s >= 2 * dt):
            raise UserError(f"estimator.window_s: expected at least two steps ({2 * dt} s), got {self.window_s}")
        if not (np.isfinite(self.warmup_s) and 0 <= self.warmup_s <= self.window_s):
            raise UserError(f"estimator.warmup_s: expected a time in [0, estimator.window_s = {self.window_s}] s, got {self.warmup_s}")
        unknown = set(self.model_error_std) - set(STATE_NAMES[:_NOISY])
        if unknown:
            raise UserError(f"estimator.model_error_std: unknown states {sorted(unknown)} (expected some of {', '.join(STATE_NAMES[:_NOISY])})")
        for k, v in self.model_error_std.items():
            if not (np.isfinite(v) and v >= 0):
                raise UserError(f"estimator.model_error_std.{k}: expected a standard deviation >= 0, got {v}")


def prediction_function(vehicle: VehicleParams, dt: float, substeps: int) -> ca.Function:
    """(x, u) -> (x_next, dx_next/dx dense (NX, NX)) over one loop step."""
    f = step_function(vehicle, dt, substeps)
    x, u = ca.SX.sym("x", NX), ca.SX.sym("u", NU)
    x_next = f(x, u)
    return ca.Function("prediction", [x, u], [x_next, ca.densify(ca.jacobian(x_next, x))], ["x", "u"], ["x_next", "J"])


class InnovationEstimator(Stateful):
    """The windowed innovation estimate for a loop of step ``dt`` (s); ``vehicle`` is the model it predicts with.

    Per step: ``predict`` with the plant's state and input as the measurement gives them, then ``update``
    with the next measurement. ``sigma()`` is the estimate by ``disturbance.SIGMA_KEYS`` once ``ready``. Its state:
    the window of innovations, and a prediction that waits for its measurement.
    """

    STATE = ("_n", "_pending", "sigma_by_key", "_e2_sum", "_e2", "_jj")

    def __init__(self, vehicle: VehicleParams, settings: EstimatorSettings, dt: float, substeps: int,
                 native: NativeBuild | None = None) -> None:
        """With ``native`` the prediction runs compiled (the same values bit for bit), else interpreted."""
        settings.check(dt)
        self.settings = settings
        f = prediction_function(vehicle, dt, substeps)
        self._f = FastCall(native.function(f) if native is not None else f)
        self.window = int(round(settings.window_s / dt))
        self.warmup = max(int(round(settings.warmup_s / dt)), 1)
        m = np.zeros(_NOISY)
        for name, v in settings.model_error_std.items():
            m[STATE_NAMES.index(name)] = v
        self._m2 = m**2
        self._e2 = np.zeros((self.window, _NOISY))
        self._jj = np.zeros((self.window, _NOISY, _NOISY))
        self.reset()

    def reset(self) -> None:
        self._n = 0
        self._pending = False
        self.sigma_by_key = np.full(len(SIGMA_KEYS), np.nan)
        self._e2_sum = np.zeros(_NOISY)

    def snapshot(self) -> dict:
        return {**super().snapshot(), "prediction": [r.copy() for r in self._f.res]}

    def restore(self, snap: dict) -> None:
        super().restore(snap)
        for buffer, saved in zip(self._f.res, snap["prediction"]):
            buffer[...] = saved

    def predict(self, x0: np.ndarray, u: np.ndarray) -> None:
        """The model's step from ``x0`` (the plant's start state as the measurement has it) with the plant input ``u``."""
        self._f.args[0][:] = x0
        self._f.args[1][:] = u
        self._f()
        self._pending = True

    def update(self, z: np.ndarray) -> None:
        """Take the measurement ``z`` (NX,) that follows the last ``predict``."""
        if not self._pending:
            return
        e = z[:_NOISY] - self._f.res[0][:_NOISY]
        e[_PSI] = wrap_angle(e[_PSI])
        J = self._f.res[1].reshape(NX, NX, order="F")[:_NOISY, :_NOISY]
        i = self._n % self.window
        self._e2[i] = e * e
        self._jj[i] = J * J
        self._e2_sum += self._e2[i]
        self._n += 1
        self._pending = False
        used = min(self._n, self.window)
        if self.ready:
            rhs = self._e2[:used].mean(axis=0) - self._m2
            s = np.maximum(np.linalg.solve(np.eye(_NOISY) + self._jj[:used].mean(axis=0), rhs), 0.0)
            self.sigma_by_key = np.sqrt([np.mean(s[list(STATE_OF[k])]) for k in SIGMA_KEYS])

    def innovation_rms(self) -> dict[str, float]:
        """The RMS innovation of each noisy state since ``reset`` (SI units): on a noise-free run, the
        model's one-step error (``model_error_std``)."""
        rms = np.sqrt(self._e2_sum / max(self._n, 1))
        return dict(zip(STATE_NAMES[:_NOISY], map(float, rms)))

    @property
    def ready(self) -> bool:
        return self._n >= self.warmup

    def sigma(self) -> dict[str, float]:
        """The estimated standard deviations by ``SIGMA_KEYS`` (xy: the root mean of x and y's variances); NaN
        before ``ready``. ``sigma_by_key`` holds them as an array, in ``SIGMA_KEYS`` order."""
        return dict(zip(SIGMA_KEYS, map(float, self.sigma_by_key)))
