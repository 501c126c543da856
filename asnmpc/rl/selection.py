"""Policy selection during training: deterministic episodes on fixed seeds, ranked by a score in metres."""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from stable_baselines3.common.callbacks import EvalCallback

from asnmpc.atomic import write_text_atomic
from asnmpc.errors import read_json
from asnmpc.rl.checkpoint import save_policy_atomic
from asnmpc.rl.records import append_eval_row


SCORES = ("e_lat", "return")


@dataclass(frozen=True)
class SelectionScore:
    """How an evaluation ranks policies (lower is better).

    ``by="e_lat"``, in metres: the mean over episodes of the max |e_lat|, plus ``early_stop_m`` per early-stopped
    episode (off the track, a NaN) and ``violated_interval_m`` and ``infeasible_interval_m`` per interval (one
    agent step) with a true-h violation or an infeasible SNMPC call, each averaged over the episodes. All zero
    but the first: the max |e_lat| with early stops alone.

    ``by="return"``: minus the mean episode return, the paper's reward (Eq. 6) that the agent is trained on, which
    weighs tracking, violations and infeasible calls per interval by itself (the weights above are not used).
    """

    early_stop_m: float = 10.0
    violated_interval_m: float = 0.0
    infeasible_interval_m: float = 0.0
    by: str = "e_lat"

    def __call__(self, e_lat: np.ndarray, early: np.ndarray, violated: np.ndarray, infeasible: np.ndarray, mean_return: float) -> float:
        """The score of episodes with these max |e_lat| (m), early-stop flags and interval counts, and this mean
        episode return."""
        if self.by == "return":
            return -float(mean_return)
        return float(np.mean(e_lat) + self.early_stop_m * np.mean(early) + self.violated_interval_m * np.mean(violated)
                     + self.infeasible_interval_m * np.mean(infeasible))


EVALUATED_DIR = "evaluated"  # in a training folder with ppo.keep_evaluated: each evaluated policy, by its step


def kept_policies(folder: Path) -> dict[int, Path]:
    """The policies kept in ``folder``'s ``evaluated/`` (``<step>.zip``), by step, in order."""
    return dict(sorted((int(p.stem), p) for p in (Path(folder) / EVALUATED_DIR).glob("*.zip") if p.stem.isdigit()))


class SeededEval(EvalCallback):
    """SB3's evaluation callback, run on the same seeds at every evaluation so that the results compare.

    Each evaluation plays ``n_episodes`` deterministic episodes (in parallel when ``eval_env`` has several
    workers) and ranks the policy by ``score`` (``SelectionScore``). A row goes to ``eval.csv`` (the mean
    violated and infeasible intervals per episode with it); a new lowest score is saved atomically as
    ``best.zip`` and kept in ``eval.json``, so the best survives a resume. One episode's return picked worse
    policies: max |e_lat| varies a lot by seed. A new training is evaluated before its first step too: its
    first row scores the starting policy, which stays ``best.zip`` until a later one beats it. With
    ``keep_evaluated`` every evaluated policy is kept too, as ``evaluated/<steps>.zip``, for a selection on
    more seeds afterwards.
    """

    def __init__(self, eval_env, folder: Path, eval_freq: int, n_episodes: int, seed: int, score: SelectionScore,
                 best_name: str = "best.zip", between_steps: Callable[[], None] = lambda: None, keep_evaluated: bool = False) -> None:
        super().__init__(eval_env, n_eval_episodes=n_episodes, eval_freq=eval_freq, deterministic=True, warn=False, verbose=0)
        self.folder, self.seed, self.score, self.best_name, self.between_steps = folder, seed, score, best_name, between_steps
        self.keep_evaluated = keep_evaluated
        state = folder / "eval.json"
        self.best_score = float(read_json(state, "best_score")["best_score"]) if state.is_file() else float("inf")
        self._running: dict[int, tuple[float, int, int]] = {}  # worker -> its episode so far: max |e_lat|, violated, infeasible
        self._episodes: list[tuple[float, bool, int, int]] = []  # max |e_lat| (m), early stop, violated, infeasible intervals

    def _log_success_callback(self, locals_: dict, globals_: dict) -> None:
        """Called by ``evaluate_policy`` after every step of every evaluation worker ``i``: per episode, its
        max |e_lat| (m), the violated and infeasible intervals and, at its end, whether it stopped early. Then
        ``between_steps`` runs (it may raise, e.g. ``StopRequest.check``: every worker has answered by then)."""
        super()._log_success_callback(locals_, globals_)
        i, info = locals_["i"], locals_["info"]
        e_lat, violated, infeasible = self._running.pop(i, (0.0, 0, 0))
        e_lat = max(e_lat, float(info.get("max_abs_e_lat_m", 0.0)))
        violated, infeasible = violated + bool(info.get("violated", False)), infeasible + bool(info.get("infeasible", False))
        if locals_["done"]:
            early = info.get("stop_reason") not in (None, "duration", "lap")
            self._episodes.append((e_lat, early, violated, infeasible))
        else:
            self._running[i] = (e_lat, violated, infeasible)
        self.between_steps()

    def _on_training_start(self) -> None:
        # Count calls from the step counter, so that a resumed training evaluates at the same steps.
        self.n_calls = self.num_timesteps // self.training_env.num_envs
        if self.num_timesteps == 0:
            self._on_step()

    def _on_step(self) -> bool:
        due = self.eval_freq > 0 and self.n_calls % self.eval_freq == 0
        if due:
            self.eval_env.seed(self.seed)
            self._running, self._episodes = {}, []
        keep_going = super()._on_step()
        if due:
            n = int(self.num_timesteps)
            e_lat, early, violated, infeasible = np.array(self._episodes, dtype=float).T
            score = self.score(e_lat, early, violated, infeasible, float(self.last_mean_reward))
            append_eval_row(self.folder / "eval.csv", [n, float(self.last_mean_reward), float(np.mean(e_lat)), int(early.sum()),
                                                        float(np.mean(violated)), float(np.mean(infeasible)), score])
            if self.keep_evaluated:
                save_policy_atomic(self.model, self.folder / EVALUATED_DIR / f"{n}.zip")
            if score < self.best_score:
                self.best_score = score
                save_policy_atomic(self.model, self.folder / self.best_name)
                write_text_atomic(self.folder / "eval.json", json.dumps({"best_score": score, "num_timesteps": n}))
        return keep_going
