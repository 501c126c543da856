"""The oracle: the ceiling of adaptation. At every switching interval it tries each (kappa, n_u) of a grid from
the loop's state (``AsnmpcEnv.snapshot``), scores it, puts the state back, and applies the best.

- ``noise=clairvoyant``: a candidate meets the run's own future noise (common random numbers): an upper bound
  for any schedule of kappa and n_u.
- ``noise=sampled``: a candidate is scored on ``draws`` fresh draws of the future noise from the current sigmas,
  the run's own unseen: what a look-ahead agent with a perfect simulator could do.
- ``objective=reward``: the sum of the paper's reward (Eq. 6) over ``lookahead`` intervals; ``e_lat``: minus
  their max |e_lat| (m). The first interval runs the candidate, the others the static default.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from asnmpc.errors import UserError, check_choice
from asnmpc.rl.env import AsnmpcEnv
from asnmpc.rl.spaces import ADAPTED, KAPPA_MAX

NOISES = ("clairvoyant", "sampled")
OBJECTIVES = ("reward", "e_lat")


@dataclass
class OracleSettings:
    """The oracle's grid (kappa on the agent's 0.1 grid in [0, 2], n_u in nodes), noise, draws, objective and
    look-ahead (intervals)."""

    noise: str = "clairvoyant"
    draws: int = 4
    objective: str = "reward"
    lookahead: int = 2
    kappa: list[float] = field(default_factory=lambda: [0.0, 0.2, 0.4, 0.7, 1.0, 1.5])
    n_u: list[int] = field(default_factory=lambda: [5, 15, 25, 38])

    def check(self, n_p: int) -> None:
        """A ``UserError`` for a grid or setting no oracle can run with (``n_p``: the SNMPC's nodes)."""
        check_choice("oracle.noise", self.noise, NOISES)
        check_choice("oracle.objective", self.objective, OBJECTIVES)
        if not self.kappa or not self.n_u:
            raise UserError(f"oracle.kappa, oracle.n_u: expected a grid of at least one value each, got {list(self.kappa)} and {list(self.n_u)}")
        bad = [k for k in self.kappa if not (0.0 <= k <= KAPPA_MAX and abs(k * 10 - round(k * 10)) < 1e-9)]
        if bad:
            raise UserError(f"oracle.kappa: expected values in [0, {KAPPA_MAX:g}] on the agent's 0.1 grid, got {bad}")
        bad = [n for n in self.n_u if int(n) != n or not 1 <= n <= n_p]
        if bad:
            raise UserError(f"oracle.n_u: expected whole numbers of nodes in [1, {n_p}], got {bad}")
        for key in ("draws", "lookahead"):
            if getattr(self, key) < 1:
                raise UserError(f"oracle.{key}: expected >= 1, got {getattr(self, key)}")

    @property
    def grid(self) -> list[tuple[float, int]]:
        return [(float(k), int(n)) for k in self.kappa for n in self.n_u]


class Oracle:
    """Picks each interval's (kappa, n_u) for ``env`` (an environment of the SNMPC with PCE samples) by trying the
    grid; ``seed`` seeds the sampled draws. ``choose`` returns the action and every candidate's score. Where the
    environment adapts one of the two (``adapt=kappa`` or ``uph``), the other keeps its fixed value in every candidate,
    and that dimension of the settings' grid is not used."""

    def __init__(self, env: AsnmpcEnv, settings: OracleSettings, seed: int = 0) -> None:
        adapted = ADAPTED[env.codec.mode]
        if not adapted or not env.mpc.stochastic:
            raise UserError("asnmpc-oracle: expected the SNMPC with PCE samples adapting kappa, n_u or both (controller=snmpc, "
                            f"adapt=both, kappa or uph; got adapt={env.codec.mode})")
        settings.check(env.codec.n_p)
        self.env, self.s, self.seed = env, settings, seed
        c = env.codec
        kappas, n_us = (settings.kappa if "kappa" in adapted else [c.kappa]), (settings.n_u if "n_u" in adapted else [c.n_u])
        self.grid = [(float(k), int(n)) for k in kappas for n in n_us]
        self.default = self.action(c.kappa, c.n_u)

    def action(self, kappa: float, n_u: int) -> np.ndarray:
        """The environment's action of (kappa, n_u)."""
        return self.env.codec.encode(kappa, n_u)

    def score(self, action: np.ndarray, draw: int | None = None) -> float:
        """The objective of ``action`` for the next interval and the static default after it (from the state
        the environment is in); with ``draw``, on that fresh draw of the future noise."""
        env, s = self.env, self.s
        if draw is not None:
            loop = env.loop
            rng = np.random.default_rng([self.seed, loop.k, draw])
            loop.noise.redraw(loop.k, rng)
        total, worst = 0.0, 0.0
        for i in range(s.lookahead):
            _, reward, terminated, truncated, info = env.step(action if i == 0 else self.default)
            total, worst = total + reward, max(worst, info["max_abs_e_lat_m"])
            if terminated or truncated:
                break
        return total if s.objective == "reward" else -worst

    def choose(self) -> tuple[np.ndarray, list[tuple[float, int, float]]]:
        """The best candidate's action and each candidate's (kappa, n_u, score); the environment is as it was."""
        snap = self.env.snapshot()
        scores = []
        for kappa, n_u in self.grid:
            action = self.action(kappa, n_u)
            draws = [None] if self.s.noise == "clairvoyant" else range(self.s.draws)
            values = []
            for d in draws:
                self.env.restore(snap)
                values.append(self.score(action, d))
            scores.append((kappa, n_u, float(np.mean(values))))
        self.env.restore(snap)
        best = int(np.argmax([sc for _, _, sc in scores]))  # the first of equals
        return self.action(*scores[best][:2]), scores
