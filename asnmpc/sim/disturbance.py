"""Gaussian state-estimation noise with standard deviations re-drawn from ranges every period.

The noise acts on the measured state the controller sees, never on the true state. Components:
x_pos, y_pos (one sigma_xy), psi, v_lon, v_lat, psi_dot, delta_f; the acceleration state is clean.
Seeded: the same seed gives the same sigma schedule and the same standard-normal draws, whatever the
controller does (common random numbers).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from asnmpc.errors import UserError
from asnmpc.snapshot import Stateful
from asnmpc.vehicle.model import NX

SIGMA_KEYS = ("xy", "psi", "v_lon", "v_lat", "psi_dot", "delta_f")
SIGMA_W_KEYS = ("v_lon", "v_lat", "psi_dot")  # the sigmas the SNMPC assumes (its sigma_w), in its order
# Which state index each sigma key perturbs (xy drives two states).
STATE_OF = {"xy": (0, 1), "psi": (2,), "v_lon": (3,), "v_lat": (4,), "psi_dot": (5,), "delta_f": (6,)}
# The same as a 0/1 matrix (sigma key, state): a row of sigmas times it gives the per-state sigmas, exactly.
_SPREAD = np.array([[float(i in STATE_OF[k]) for i in range(NX)] for k in SIGMA_KEYS])


@dataclass
class SigmaRanges:
    """Uniform ranges [lo, hi] for each standard deviation (SI units)."""

    ranges: dict[str, tuple[float, float]]

    def __post_init__(self) -> None:
        unknown = set(self.ranges) - set(SIGMA_KEYS)
        if unknown:
            raise UserError(f"disturbance: unknown sigma keys {sorted(unknown)} (expected {', '.join(SIGMA_KEYS)})")
        for k, r in self.ranges.items():
            if len(r) != 2:
                raise UserError(f"disturbance.sigma.{k}: expected a range [lo, hi], got {list(r)}")
            lo, hi = float(r[0]), float(r[1])
            if not (np.isfinite(lo) and np.isfinite(hi)):
                raise UserError(f"disturbance.sigma.{k}: range must be finite, got [{lo}, {hi}]")
            if lo < 0 or hi < 0:
                raise UserError(f"disturbance.sigma.{k}: sigma below zero in [{lo}, {hi}]; expected >= 0")
            if hi < lo:
                raise UserError(f"disturbance.sigma.{k}: reversed range [{lo}, {hi}]; expected lo <= hi")

    @property
    def noise_free(self) -> bool:
        """No range, or every upper bound 0: no noise at all."""
        return all(hi == 0 for _, hi in self.ranges.values())


class NoiseProcess(Stateful):
    """Pre-drawn noise for a run of ``n_steps`` steps of ``dt`` seconds; its state is the draws and their schedule."""

    STATE = ("sigma_schedule", "_state_sigma", "_z")

    def __init__(self, ranges: SigmaRanges, n_steps: int, dt: float, period_s: float, seed: int) -> None:
        self.ranges = ranges
        self.dt = dt
        self.n_steps = n_steps
        self.period_steps = max(int(round(period_s / dt)), 1)
        self.reseed(seed)

    def reseed(self, seed: int) -> None:
        """Draw the sigma schedule and the standard-normal draws from ``seed``."""
        n_periods = self.n_steps // self.period_steps + 1
        rng_sigma, rng_noise = (np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(2))
        lo = np.array([self.ranges.ranges.get(k, (0.0, 0.0))[0] for k in SIGMA_KEYS], dtype=float)
        hi = np.array([self.ranges.ranges.get(k, (0.0, 0.0))[1] for k in SIGMA_KEYS], dtype=float)
        self.sigma_schedule = lo + (hi - lo) * rng_sigma.random((n_periods, len(SIGMA_KEYS)))
        self._state_sigma = self.sigma_schedule @ _SPREAD
        self._z = rng_noise.standard_normal((self.n_steps, NX))
        self._z[:, 7] = 0.0

    def redraw(self, step: int, rng: np.random.Generator) -> None:
        """Fresh standard-normal draws from ``rng`` for the steps from ``step`` on (the same sigma schedule)."""
        future = self._z[step:]
        future[:] = rng.standard_normal(future.shape)
        future[:, 7] = 0.0

    def sigma_at(self, step: int) -> dict[str, float]:
        """The sigmas in force at ``step``."""
        row = self.sigma_schedule[step // self.period_steps]
        return dict(zip(SIGMA_KEYS, map(float, row)))

    def state_sigma(self, step: int) -> np.ndarray:
        """Per-state standard deviations (NX,) at ``step`` (a view: do not modify)."""
        return self._state_sigma[step // self.period_steps]

    def noise(self, step: int) -> np.ndarray:
        """Additive noise on the state (NX,) at ``step``."""
        return self.state_sigma(step) * self._z[step]

    def schedule_table(self) -> list[dict[str, float]]:
        """The sigma schedule, one row per period, for the run log."""
        return [{"t_start_s": i * self.period_steps * self.dt, **dict(zip(SIGMA_KEYS, map(float, r)))} for i, r in enumerate(self.sigma_schedule)]
