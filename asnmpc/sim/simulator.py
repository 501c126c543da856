"""The closed loop: plant (RK4 at Ts_sim), state-estimation noise, planner, controller, and the log."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from asnmpc.control.base import Controller
from asnmpc.errors import UserError, check_choice
from asnmpc.fastcall import FastCall
from asnmpc.native import NativeBuild
from asnmpc.sim.actuation import Actuation
from asnmpc.sim.disturbance import SIGMA_KEYS, NoiseProcess
from asnmpc.sim.estimator import PAPER_WINDOWS, MovingAverage
from asnmpc.sim.metrics import summarize
from asnmpc.sim.sigma_estimator import InnovationEstimator
from asnmpc.snapshot import Stateful
from asnmpc.track.projection import Projector
from asnmpc.track.reference import ArcLengthPlanner, Planner
from asnmpc.track.track import Track
from asnmpc.vehicle.ggv import Ggv
from asnmpc.vehicle.model import INPUT_NAMES, STATE_NAMES, net_acceleration_max, step_function
from asnmpc.vehicle.params import VehicleParams


REFERENCES = ("arc_length", "retimed", "timed")
# Logged per step besides the states and inputs, in the log's column order ("t" first).
SERIES = ("t", "a_applied", "ref_x", "ref_y", "ref_yaw", "ref_v", "s", "e_lat", "e_v", "h", "solve_ms")
REFERENCE_FROM = ("true", "measured")


@dataclass
class SimSettings:
    """Loop settings: step ``dt`` (s), RK4 ``substeps`` of the plant, ``duration_s``, how far past a border
    counts as off track (m), the tolerance on h > 1 for a violation, the start arc length (m), and
    whether to stop at the end of the first lap. The parts of the loop around the controller:

    - ``actuation``: ``planned_acceleration`` (the plant gets the plan's acceleration one T_s ahead) or
      ``jerk`` (the plant integrates the jerk), see ``sim.actuation``;
    - ``estimate_window``: measurements per state in the moving-average estimate (``sim.estimator``);
    - ``reference``: the planner's window, ``arc_length`` (the authors', ``ArcLengthPlanner``),
      ``retimed`` (re-timed from the measured speed) or ``timed`` (timed at v_ref), see ``track.reference``;
    - ``reference_from``: whether the window starts at the ``true`` or the ``measured`` position.
    """

    dt: float = 0.02
    substeps: int = 4
    duration_s: float = 110.0
    off_track_margin_m: float = 1.0
    h_tolerance: float = 0.02
    start_s: float = 0.0
    stop_at_lap: bool = False
    actuation: str = "planned_acceleration"
    estimate_window: dict[str, int] = field(default_factory=lambda: dict(PAPER_WINDOWS))
    reference: str = "arc_length"
    reference_from: str = "true"

    def check(self) -> None:
        """A ``UserError`` for settings no loop can run with."""
        for key in ("dt", "duration_s"):
            val = getattr(self, key)
            if not (np.isfinite(val) and val > 0):
                raise UserError(f"sim.{key}: expected a positive number of seconds, got {val}")
        if self.duration_s < self.dt:
            raise UserError(f"sim.duration_s: expected at least one step of sim.dt = {self.dt} s, got {self.duration_s}")
        if self.substeps < 1:
            raise UserError(f"sim.substeps: expected at least 1, got {self.substeps}")
        check_choice("sim.reference_from", self.reference_from, REFERENCE_FROM)
        check_choice("sim.reference", self.reference, REFERENCES)
        if not (np.isfinite(self.off_track_margin_m) and self.off_track_margin_m >= 0):
            raise UserError(f"sim.off_track_margin_m: expected a distance >= 0 m, got {self.off_track_margin_m}")


@dataclass
class SimResult:
    log: pd.DataFrame
    summary: dict
    sigma_schedule: list[dict[str, float]]


def initial_state(track: Track, s0: float, vehicle: VehicleParams) -> np.ndarray:
    """On the race line at arc length ``s0``, aligned, at the reference speed and acceleration, steering
    at the kinematic angle."""
    x, y, yaw, kappa, v, a = (float(f) for f in track.fields_at(("x", "y", "yaw", "kappa", "v_ref", "a_ref"), s0))
    return np.array([x, y, yaw, v, 0.0, v * kappa, np.arctan(vehicle.wheelbase * kappa), a])


def make_planner(track: Track, settings: SimSettings, n_points: int, dt: float, vehicle: VehicleParams,
                 native: NativeBuild | None = None) -> Planner | ArcLengthPlanner:
    """The reference window that ``settings.reference`` names, for a controller that wants ``n_points``
    points ``dt`` apart; ``vehicle`` is what the re-timing planner accelerates with; ``native`` compiles its projection."""
    settings.check()
    projector = Projector(track, native=native)
    if settings.reference == "arc_length":
        return ArcLengthPlanner(track, n_points, dt, projector)
    return Planner(track, n_points, dt, net_acceleration_max(vehicle) if settings.reference == "retimed" else None, projector=projector)


class ClosedLoop(Stateful):
    """Runs a controller on a track against a plant with its own parameters (model mismatch allowed).

    Each step: the noise is added to the true state (the plant never sees it), the estimator smooths
    the measurement, the planner takes the reference window from the true or the measured position,
    the controller solves, and the actuation passes its output to the plant, which integrates over dt.
    ``x_est`` and ``ref`` are what the controller gets at the next step (set at ``reset`` and after
    every step), so an agent observes exactly what the controller will see.

    ``snapshot()`` is everything that decides the rest of a run (the plant, the measurement, estimate and
    window at hand, the progress, the step and the log's position, and the state of the controller, the
    planner, the projection, the estimators and the noise), as a picklable dict; ``restore`` puts it back, in
    this loop or in another built from the same config, and the run goes on as it would have.
    """

    STATE = ("x", "x_meas", "x_est", "ref", "_proj", "_progress", "_s_prev", "k", "lap_time", "stop_reason")

    def __init__(self, track: Track, plant: VehicleParams, controller: Controller, settings: SimSettings, noise: NoiseProcess | None = None,
                 sigma_listener: Callable[[dict[str, float]], None] | None = None, planner_vehicle: VehicleParams | None = None,
                 sigma_estimator: InnovationEstimator | None = None,
                 estimate_listener: Callable[[dict[str, float] | None], None] | None = None,
                 native: NativeBuild | None = None) -> None:
        """``sigma_listener`` is told the noise's sigmas at the start and whenever they are re-drawn
        (all zero without noise): the hook for a controller that assumes the simulated sigmas.
        ``planner_vehicle``: the vehicle the re-timing planner accelerates with (default: the plant).
        ``sigma_estimator`` estimates the noise from the measurements and the plant's inputs (logged as
        ``est_sigma_<key>``); ``estimate_listener`` is told its estimate at every step once it is ready, and
        None at the start: the hook for a controller that assumes the estimated sigmas. With ``native`` the loop's
        own work runs compiled (the plant's RK4 step, the projections, the moving average; the same values bit for
        bit), else interpreted."""
        settings.check()
        self.plant = plant
        self.controller = controller
        self.cfg = settings
        self.noise = noise
        self.sigma_listener = sigma_listener
        self.sigma_estimator = sigma_estimator
        self.estimate_listener = estimate_listener
        self.ggv = Ggv(plant.ggv)
        self.native = native
        step = step_function(plant, settings.dt, settings.substeps, "plant")
        self._step = FastCall(native.function(step) if native is not None else step)
        self.planner_vehicle = planner_vehicle or plant
        self.set_track(track)
        self.estimator = MovingAverage(settings.estimate_window, native)
        self.actuation = Actuation(settings.actuation, controller.horizon[1])

    def set_track(self, track: Track) -> None:
        """Run on ``track`` from the next ``reset``: its reference window and the projection of the truth."""
        self.track = track
        self.planner = make_planner(track, self.cfg, *self.controller.horizon, self.planner_vehicle, self.native)
        self.truth_projector = Projector(track, native=self.native)

    @property
    def n_steps(self) -> int:
        return int(round(self.cfg.duration_s / self.cfg.dt))

    def reset(self, start_s: float | None = None) -> np.ndarray:
        """Put the vehicle on the race line (at ``start_s``, default the config's) and clear the log."""
        cfg, track = self.cfg, self.track
        self.x = initial_state(track, cfg.start_s if start_s is None else start_s, self.plant)
        self.controller.reset(self.x.copy())
        self.planner.reset()
        self.truth_projector.reset()
        self.estimator.reset()
        if self.sigma_estimator is not None:
            self.sigma_estimator.reset()
        if self.estimate_listener is not None:
            self.estimate_listener(None)
        self._new_log()
        self._progress = 0.0
        self.k = 0
        self.lap_time: float | None = None
        self.stop_reason: str | None = None
        if self.sigma_listener is not None:
            self.sigma_listener(self.noise.sigma_at(0) if self.noise is not None else dict.fromkeys(SIGMA_KEYS, 0.0))
        self._measure()
        self._s_prev = self._proj.s
        return self.x.copy()

    def _parts(self) -> dict[str, Stateful]:
        parts = {"controller": self.controller, "planner": self.planner, "truth_projector": self.truth_projector,
                 "estimator": self.estimator, "sigma_estimator": self.sigma_estimator, "noise": self.noise}
        return {name: part for name, part in parts.items() if part is not None}

    def snapshot(self, log: bool = False) -> dict:
        """The loop's state now (see the class); with ``log`` also the steps logged so far (else ``restore`` keeps
        the log this loop holds before the snapshot's step)."""
        snap = {**super().snapshot(), **{name: part.snapshot() for name, part in self._parts().items()}}
        if log:
            k = self.k
            snap["log"] = {"states": self._states[:, :k].copy(), "inputs": self._inputs[:k].copy(), "status": self._status[:k].copy(),
                           "cols": {n: c[:k].copy() for n, c in self._cols.items()}, "extra": {n: c[:k].copy() for n, c in self._extra.items()},
                           "sigma_est": self._sigma_est[:k].copy() if self.sigma_estimator is not None else None}
        return snap

    def restore(self, snap: dict) -> None:
        """Put back a ``snapshot``: the steps from its step on are unlogged again."""
        super().restore(snap)
        for name, part in self._parts().items():
            part.restore(snap[name])
        if not hasattr(self, "_states"):  # a loop that has not run yet
            self._new_log()
        k, saved = self.k, snap.get("log")
        if saved is not None:
            self._states[:, :k], self._inputs[:k], self._status[:k] = saved["states"], saved["inputs"], saved["status"]
            for name, col in saved["cols"].items():
                self._cols[name][:k] = col
            self._extra = {name: np.full(self.n_steps, np.nan) for name in saved["extra"]}
            for name, col in saved["extra"].items():
                self._extra[name][:k] = col
            if saved["sigma_est"] is not None:
                self._sigma_est[:k] = saved["sigma_est"]
        self._states[:, k:], self._inputs[k:], self._status[k:] = np.nan, np.nan, None
        for col in (*self._cols.values(), *self._extra.values()):
            col[k:] = np.nan
        if self.sigma_estimator is not None:
            self._sigma_est[k:] = np.nan

    def _new_log(self) -> None:
        """Empty log arrays for a whole run."""
        n = self.n_steps
        if self.sigma_estimator is not None:
            self._sigma_est = np.full((n, len(SIGMA_KEYS)), np.nan)
        self._states = np.full((3, n, len(STATE_NAMES)), np.nan)  # true, measured, estimated
        self._inputs = np.full((n, len(INPUT_NAMES)), np.nan)
        self._cols = {name: np.full(n, np.nan) for name in SERIES}
        self._extra: dict[str, np.ndarray] = {}
        self._status = np.empty(n, dtype=object)

    def reseed(self, seed: int) -> None:
        """Draw the noise anew (sigma schedule and draws) from ``seed``; takes effect at the next ``reset``."""
        if self.noise is not None:
            self.noise.reseed(seed)

    def _measure(self) -> None:
        """Measurement, estimate and reference window for step ``k`` (from the current true state)."""
        k = self.k
        self.x_meas = self.x + (self.noise.noise(k) if self.noise is not None and k < self.noise.n_steps else 0.0)
        self.x_est = self.estimator.update(self.x_meas)
        est = self.sigma_estimator
        if est is not None:
            est.update(self.x_meas)
            if est.ready and self.estimate_listener is not None:
                self.estimate_listener(est.sigma())
        # The truth's projection serves the log of step k and, when the window starts there, the planner.
        self._proj = self.truth_projector.project(self.x[0], self.x[1])
        v = float(np.hypot(self.x_est[3], self.x_est[4]))
        if self.cfg.reference_from == "true":
            self.ref = self.planner.window(self.x[0], self.x[1], self.x_est[2], v, s_proj=self._proj.s)
        else:
            self.ref = self.planner.window(self.x_est[0], self.x_est[1], self.x_est[2], v)

    @property
    def done(self) -> bool:
        return self.stop_reason is not None

    def advance(self, n: int, on_step: Callable[[int, int], None] | None = None) -> int:
        """Simulate up to ``n`` more steps; stop early at the duration, a NaN, leaving the track or (if
        set) the end of the lap. Returns the number of steps logged."""
        cfg, track, total = self.cfg, self.track, self.n_steps
        done_before = self.k
        while n > 0 and not self.done:
            k, x = self.k, self.x
            if k >= total:
                self.stop_reason = "duration"
                break
            t = k * cfg.dt
            if self.sigma_listener is not None and self.noise is not None and k > 0 and k % self.noise.period_steps == 0:
                self.sigma_listener(self.noise.sigma_at(k))
            x_est, ref = self.x_est, self.ref
            u, info = self.controller.step(x_est, ref)
            x_plant, u_plant = self.actuation.apply(x, u, x_est)
            if self.sigma_estimator is not None:
                self._sigma_est[k] = self.sigma_estimator.sigma_by_key
                self.sigma_estimator.predict(*self.actuation.apply(self.x_meas, u, x_est))  # the plant's step as measured
            # Log the state at t with the input applied from t.
            proj = self._proj
            cols = self._cols
            cols["t"][k] = t
            self._states[0, k], self._states[1, k], self._states[2, k] = x, self.x_meas, x_est
            self._inputs[k] = u
            cols["a_applied"][k] = x_plant[7]
            cols["ref_x"][k], cols["ref_y"][k], cols["ref_yaw"][k], cols["ref_v"][k] = ref.x[0], ref.y[0], ref.yaw[0], ref.v[0]
            cols["s"][k] = proj.s
            cols["e_lat"][k] = proj.e_lat
            cols["solve_ms"][k] = info.solve_ms
            self._status[k] = info.status
            extra = self._extra
            for key, val in info.values.items():
                series = extra.get(key)
                if series is None:
                    series = extra[key] = np.full(total, np.nan)
                series[k] = val
            self.k = k + 1
            n -= 1
            if on_step is not None:
                on_step(k, total)

            d = proj.s - self._s_prev
            self._progress += (d + 0.5 * track.length) % track.length - 0.5 * track.length
            self._s_prev = proj.s
            if self.lap_time is None and self._progress >= track.length:
                self.lap_time = t
                if cfg.stop_at_lap:
                    self.stop_reason = "lap"
                    break
            w_l, w_r = track.fields_on_segment(("w_left", "w_right"), proj.index, proj.along)
            if proj.e_lat > w_l + cfg.off_track_margin_m or proj.e_lat < -(w_r + cfg.off_track_margin_m):
                self.stop_reason = "off_track"
                break
            self._step.args[0][:] = x_plant
            self._step.args[1][:] = u_plant
            self._step()
            self.x = self._step.res[0].copy()
            if not np.isfinite(self.x).all():
                self.stop_reason = "nan"
                break
            if self.k >= total:
                self.stop_reason = "duration"
                break
            self._measure()
        self._log_speed_and_h(done_before, self.k)
        return self.k - done_before

    def _log_speed_and_h(self, start: int, stop: int) -> None:
        """The speed error e_v (m/s) against v_ref at the truth's projection and the true h of steps
        ``start:stop``, from their logged states, at once."""
        x, cols = self._states[0, start:stop], self._cols
        v_true = np.hypot(x[:, 3], x[:, 4])
        cols["e_v"][start:stop] = v_true - self.track.at("v_ref", cols["s"][start:stop])
        cols["h"][start:stop] = self.ggv.h(cols["a_applied"][start:stop], x[:, 3] * x[:, 5], v_true)

    def series(self, name: str, start: int, stop: int) -> np.ndarray:
        """One logged column (a name of ``SERIES``, or ``status``) over the steps ``start:stop``, without building
        ``log``'s DataFrame (a view: the next ``reset`` overwrites it)."""
        return self._status[start:stop] if name == "status" else self._cols[name][start:stop]

    def log(self, start: int = 0, stop: int | None = None) -> pd.DataFrame:
        """The logged steps ``start:stop`` as a DataFrame."""
        stop = self.k if stop is None else stop
        cols = self._cols
        data = {"t": cols["t"][start:stop]}
        for i, name in enumerate(STATE_NAMES):
            for prefix, states in zip(("", "meas_", "est_"), self._states):
                data[prefix + name] = states[start:stop, i]
        for i, name in enumerate(INPUT_NAMES):
            data[name] = self._inputs[start:stop, i]
        data.update({name: cols[name][start:stop] for name in SERIES[1:]})
        data.update({name: a[start:stop] for name, a in self._extra.items()})
        if self.sigma_estimator is not None:
            data.update({f"est_sigma_{key}": self._sigma_est[start:stop, i] for i, key in enumerate(SIGMA_KEYS)})
        data["status"] = self._status[start:stop]
        return pd.DataFrame(data)

    def result(self) -> SimResult:
        log = self.log()
        summary = summarize(log, self.stop_reason or "duration", self.lap_time, self.cfg.h_tolerance)
        schedule = self.noise.schedule_table() if self.noise is not None else []
        return SimResult(log=log, summary=summary, sigma_schedule=schedule)

    def run(self, on_step: Callable[[int, int], None] | None = None) -> SimResult:
        """Simulate a whole run from the configured start."""
        self.reset()
        self.advance(self.n_steps, on_step)
        return self.result()
