"""``asnmpc/ASNMPC-v0``: one step sets kappa and T_u, then the SNMPC drives for T_sw = 0.8 T_p.

Observation (float32, each entry value / scale, see ``spaces.observation_fields``): the measured ego
kinematic state (v_lon, v_lat, psi_dot, delta_f, a); the last interval's max |e_lat|, max |e_v|, whether
any SNMPC call was infeasible, whether a constraint was violated; the SNMPC's assumed sigma_w; the
current kappa and T_u / T_p; the reference ahead (x, y in the measured ego frame, v) at every
``ref_stride``-th of the N_p + 1 reference points; and with ``observe_estimate`` the online estimate of
sigma_w. With ``choose_estimate`` the agent also picks, for each interval, whether the SNMPC assumes the
configured sigma_w (the assumption, which the sigma fields then always show) or the online estimate. No map
coordinate enters, so the observation does not change under a rigid motion of the whole map.

Reward (paper Eq. 6): -A if any call in the interval had a status other than ``ok``; 0 (``reward_violated``)
if the true vehicle's h exceeded 1 + tolerance or it left the track; else A exp(-max |e_lat| / sigma_lat).
With ``reward_violated_mode: add`` a violated interval earns the tracking term plus ``reward_violated`` instead,
so its lateral error still counts.
A ``kappa_schedule`` replaces the agent's kappa on given stretches of the track (a hand placement to compare with).
An episode is one lap (terminated), or ends on leaving the track or a NaN (terminated); it is
truncated at the first infeasible interval (when configured) or at the time limit.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from asnmpc.rl.spaces import ActionCodec, observation_fields
from asnmpc.sim.disturbance import SIGMA_W_KEYS
from asnmpc.sim.simulator import ClosedLoop
from asnmpc.snapshot import capture, put_back
from asnmpc.track.track import Track

OBS_CLIP = 10.0


def switch_steps(switch_fraction: float, n_p: int, ts: float, dt: float) -> int:
    """Closed-loop steps of one agent interval: T_sw = ``switch_fraction`` N_p T_s (s), at least one step of ``dt``."""
    return max(int(round(switch_fraction * n_p * ts / dt)), 1)


@dataclass
class KappaSchedule:
    """A hand placement of the tightening: an interval whose stretch of the reference (the part of the window the
    SNMPC will have driven when the agent acts next) reaches one of ``spans`` ([s_start_m, s_end_m) along
    ``track``) runs at ``kappa`` instead of the agent's choice. No spans: off."""

    track: str = ""
    spans: list[Any] = field(default_factory=list)  # [s_start_m, s_end_m] pairs (OmegaConf types no nested list of floats)
    kappa: float = 0.0


@dataclass
class EnvSettings:
    """Environment settings: switching time as a fraction of T_p, reward peak ``A`` and spread
    ``sigma_lat_m`` (m), truncation, time limit (s), random start, reference subsampling."""

    switch_fraction: float = 0.8
    reward_A: float = 1.0
    reward_violated: float = 0.0  # the reward of a violated interval (the paper's 0; negative: a penalty, as -A for an infeasible one)
    reward_violated_mode: str = "replace"  # replace: a violated interval earns reward_violated (the paper); add: tracking term + it
    sigma_lat_m: float = 1.0
    truncate_on_infeasible: bool = True
    time_limit_s: float = 150.0
    random_start: bool = True
    ref_stride: int = 2
    stop_at_lap: bool = True  # evaluation runs a fixed duration instead
    # Episode tracks, one drawn uniformly per episode: track names, or ``random`` for a new random layout
    # each time (``track.generator``). Empty: ``track.name`` only.
    tracks: list[str] = field(default_factory=list)
    # Training under wrong assumptions: the SNMPC assumes the true sigma_w times a factor drawn log-uniformly
    # from [lo, hi] for each of v_lon, v_lat and psi_dot, anew each episode (``assumption_redraw: episode``) or
    # at each re-draw of the noise (``period``); the agent sees only the assumption. Empty: off.
    assumption_factor: list[float] = field(default_factory=list)
    assumption_redraw: str = "episode"
    # And emulating named wrong assumptions (conf/scenario, e.g. inaccurate): at each draw, with probability
    # ``assumption_scenario_share``, the SNMPC assumes one of these scenarios' fixed sigma_w (drawn uniformly)
    # instead; otherwise the true sigmas (times the factor, with ``assumption_factor``). Empty: off.
    assumption_scenarios: list[str] = field(default_factory=list)
    assumption_scenario_share: float = 0.5
    # The agent also observes the online noise estimate (``estimator=innovation``; the assumption until it is ready).
    observe_estimate: bool = False
    # The agent also chooses, each interval, whether the SNMPC assumes the assumption or the online estimate (the
    # assumption until it is ready); it observes both (needs ``observe_estimate``).
    choose_estimate: bool = False
    kappa_schedule: KappaSchedule = field(default_factory=KappaSchedule)


class AsnmpcEnv(gym.Env):
    """The SNMPC in its closed loop as an environment. ``loop`` is the closed loop of every command (its
    controller an SNMPC); the environment only re-seeds its noise, sets kappa and n_u, and reads what the
    controller sees. Nothing is pickled: a worker builds its own loop and solver."""

    metadata = {"render_modes": []}

    def __init__(self, loop: ClosedLoop, settings: EnvSettings, codec: ActionCodec,
                 track_source: Callable[[np.random.Generator], Track] | None = None,
                 fixed_assumptions: list[list[float]] | None = None) -> None:
        """``track_source`` draws each episode's track (from the environment's generator); None keeps the loop's.
        ``fixed_assumptions`` are the sigma_w (v_lon, v_lat m/s, psi_dot rad/s) of ``assumption_scenarios``."""
        super().__init__()
        self.loop, self.settings, self.codec = loop, settings, codec
        self.track_source = track_source
        self.track, self.mpc = loop.track, loop.controller
        n_p, ts = self.mpc.s.N, self.mpc.s.Ts
        self.n_switch = switch_steps(settings.switch_fraction, n_p, ts, loop.cfg.dt)
        self._interval_nodes = int(np.ceil(self.n_switch * loop.cfg.dt / ts))  # reference nodes one interval covers
        self.ref_idx = np.arange(0, n_p + 1, settings.ref_stride)
        self.fields = observation_fields(len(self.ref_idx), settings.observe_estimate)
        self._scale = np.array([s for _, s in self.fields], dtype=np.float64)
        self.action_space = codec.space
        self.observation_space = gym.spaces.Box(-OBS_CLIP, OBS_CLIP, shape=(len(self.fields),), dtype=np.float32)
        self._last = np.zeros(4)
        self._factor = np.ones(3)
        self._fixed = np.array(fixed_assumptions or [], dtype=np.float64).reshape(-1, 3)
        self._assumed: np.ndarray | None = None  # the fixed sigma_w of the current draw, or None for the factor
        if settings.assumption_factor or len(self._fixed):
            self._wrap_assumption()
        self._assumption = np.array(self.mpc.sigma_w)  # what the SNMPC is told to assume (sigma_w, m/s, m/s, rad/s)
        self._estimated: np.ndarray | None = None  # the online estimate of sigma_w once it is ready
        self._use_estimate = False
        if codec.choose_estimate:
            self._wrap_choice()

    def _wrap_assumption(self) -> None:
        """Make the loop's sigma hook (the accurate assumption) pass the true sigmas times ``_factor``, or with
        probability ``assumption_scenario_share`` per draw one of the fixed assumptions."""
        told = self.loop.sigma_listener
        redraw = self.settings.assumption_redraw == "period"
        lo, hi = np.log(self.settings.assumption_factor or [1.0, 1.0])
        share = self.settings.assumption_scenario_share if len(self._fixed) else 0.0

        def assume(sig: dict[str, float]) -> None:
            if redraw or self.loop.k == 0:
                self._factor = np.exp(self.np_random.uniform(lo, hi, 3))
                fixed = share > 0 and self.np_random.uniform() < share
                self._assumed = self._fixed[self.np_random.integers(len(self._fixed))] if fixed else None
            if self._assumed is not None:
                told({**sig, **dict(zip(SIGMA_W_KEYS, self._assumed))})
            else:
                told({**sig, **{k: sig[k] * f for k, f in zip(SIGMA_W_KEYS, self._factor)}})

        self.loop.sigma_listener = assume

    def _wrap_choice(self) -> None:
        """Route the loop's sigma hooks through the agent's choice: the assumption (the accurate one, as wrapped by
        ``_wrap_assumption``, or the fixed ``controller.mpc.sigma_w``) and the estimate are kept, and the SNMPC
        assumes the chosen one (the assumption while the estimate is not ready)."""
        told, prior = self.loop.sigma_listener, self._assumption.copy()

        def assume(sig: dict[str, float]) -> None:
            if told is None:
                self.mpc.set_params(sigma_w=prior)
            else:
                told(sig)
            self._assumption = np.array(self.mpc.sigma_w)
            self._apply_choice()

        def estimated(sig: dict[str, float] | None) -> None:
            self._estimated = None if sig is None else np.array([sig[k] for k in SIGMA_W_KEYS])
            self._apply_choice()

        self.loop.sigma_listener, self.loop.estimate_listener = assume, estimated

    def _apply_choice(self) -> None:
        use = self._use_estimate and self._estimated is not None
        self.mpc.set_params(sigma_w=self._estimated if use else self._assumption)

    # What decides the rest of an episode besides the loop: the last interval's figures (observed), the drawn
    # assumption and the agent's choice of the estimate.
    STATE = ("_last", "_factor", "_assumed", "_assumption", "_estimated", "_use_estimate")

    def snapshot(self) -> dict:
        """The episode's state now: the loop's (``ClosedLoop.snapshot``), this environment's and its generator's;
        restored on the episode's track."""
        return {"loop": self.loop.snapshot(), "env": capture(self, self.STATE), "rng": self.np_random.bit_generator.state}

    def restore(self, snap: dict) -> None:
        """Put back a ``snapshot``: the episode goes on as it would have from there."""
        put_back(self, snap["env"])
        self.np_random.bit_generator.state = snap["rng"]
        self.loop.restore(snap["loop"])

    def layout(self) -> dict:
        """What a policy trained on this environment expects: observation fields and action space."""
        return {
            "observation": [{"name": n, "scale": s} for n, s in self.fields],
            "action": {"mode": self.codec.mode, "nvec": self.codec.nvec, "kappa": self.codec.kappa, "n_u": self.codec.n_u,
                       **({"choose_estimate": True} if self.codec.choose_estimate else {})},
            "n_p": self.mpc.s.N,
            "ref_stride": self.settings.ref_stride,
            "n_switch_steps": self.n_switch,
        }

    def _observation(self) -> np.ndarray:
        x, ref = self.loop.x_est, self.loop.ref  # what the controller sees at its next call
        c, s = np.cos(x[2]), np.sin(x[2])
        dx, dy = ref.x[self.ref_idx] - x[0], ref.y[self.ref_idx] - x[1]
        ego = np.column_stack([c * dx + s * dy, -s * dx + c * dy, ref.v[self.ref_idx]]).ravel()
        head = [x[3], x[4], x[5], x[6], x[7], *self._last, *self._observed_assumption(), self.mpc.kappa, self.mpc.n_u / self.mpc.s.N]
        obs = np.concatenate([head, ego, self._estimate()]) / self._scale
        return np.clip(obs, -OBS_CLIP, OBS_CLIP).astype(np.float32)

    def _observed_assumption(self) -> np.ndarray:
        """The sigma_w the agent sees as the assumption: the SNMPC's own, or with ``choose_estimate`` the assumption
        whichever it assumes."""
        return self._assumption if self.codec.choose_estimate else self.mpc.sigma_w

    def _estimate(self) -> list[float]:
        """The online estimate of sigma_w (``SIGMA_W_KEYS``) with ``observe_estimate``, the assumption
        until it is ready; else nothing."""
        if not self.settings.observe_estimate:
            return []
        est = self.loop.sigma_estimator
        if not est.ready:
            return list(self._observed_assumption())
        sigma = est.sigma()
        return [sigma[k] for k in SIGMA_W_KEYS]

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """A new episode: the noise re-seeded (sigmas and draws), a start point along the lap (random with
        ``random_start``), kappa and n_u at their fixed values. ``options`` may set ``noise_seed`` and ``start_s``."""
        super().reset(seed=seed)
        noise_seed = int(self.np_random.integers(2**31 - 1))
        if options and "noise_seed" in options:
            noise_seed = int(options["noise_seed"])
        if self.track_source is not None:
            self.track = self.track_source(self.np_random)
            self.loop.set_track(self.track)
        start = float(self.np_random.uniform(0.0, self.track.length)) if self.settings.random_start else self.loop.cfg.start_s
        if options and "start_s" in options:
            start = float(options["start_s"])
        self.mpc.set_params(kappa=self.codec.kappa, n_u=self.codec.n_u)
        self._use_estimate = False
        self.loop.reseed(noise_seed)
        self.loop.reset(start)
        self._last = np.zeros(4)
        return self._observation(), {"start_s": start, "noise_seed": noise_seed}

    def _on_scheduled_span(self) -> bool:
        """Whether the coming interval's stretch of the reference reaches a span of ``kappa_schedule``."""
        spans = self.settings.kappa_schedule.spans
        if not spans:
            return False
        s = self.loop.ref.s[: self._interval_nodes + 1] % self.track.length
        return any(bool(((s >= a) & (s < b)).any()) for a, b in spans)

    def step(self, action):
        kappa, n_u = self.codec.decode(action)
        if self._on_scheduled_span():
            kappa = self.settings.kappa_schedule.kappa
        self.mpc.set_params(kappa=kappa, n_u=n_u)
        if self.codec.choose_estimate:
            self._use_estimate = self.codec.estimate_chosen(action)
            self._apply_choice()
        k0 = self.loop.k
        self.loop.advance(self.n_switch)
        loop, k1 = self.loop, self.loop.k
        stop = loop.stop_reason
        # fmax skips NaN, as pandas' max did
        max_e_lat = float(np.fmax.reduce(np.abs(loop.series("e_lat", k0, k1)))) if k1 > k0 else 0.0
        max_e_v = float(np.fmax.reduce(np.abs(loop.series("e_v", k0, k1)))) if k1 > k0 else 0.0
        infeasible = bool((loop.series("status", k0, k1) != "ok").any())
        violated = bool((loop.series("h", k0, k1) > 1.0 + loop.cfg.h_tolerance).any()) or stop == "off_track"
        A = self.settings.reward_A
        tracking = A * float(np.exp(-max_e_lat / self.settings.sigma_lat_m))
        if infeasible:
            reward = -A
        elif not violated:
            reward = tracking
        else:
            reward = self.settings.reward_violated + (tracking if self.settings.reward_violated_mode == "add" else 0.0)
        self._last = np.array([max_e_lat, max_e_v, float(infeasible), float(violated)])
        terminated = stop in ("lap", "off_track", "nan")
        truncated = not terminated and ((infeasible and self.settings.truncate_on_infeasible) or stop == "duration")
        info = {"kappa": kappa, "n_u": n_u, "max_abs_e_lat_m": max_e_lat, "infeasible": infeasible, "violated": violated,
                "stop_reason": stop, "t": self.loop.k * self.loop.cfg.dt, "estimate_chosen": self._use_estimate}
        return self._observation(), float(reward), terminated, truncated, info
