"""The resumable state of a PPO training: one atomic checkpoint with the random generators, fresh episodes at
every rollout start, and the logs put back to a checkpoint on resume.

Nothing of the environments crosses a rollout boundary (``FreshEpisodes``), so the checkpoint taken there
(``checkpoints/last.zip``, written atomically at least every ``ppo.checkpoint_every`` steps, with the one before it
kept as ``checkpoints/previous.zip``) holds the whole training state and a resume continues it exactly. SB3's ``CheckpointCallback`` saves within a rollout, where
the environments' state would be lost.
"""

from __future__ import annotations

import csv
import io
import json
import os
import random
import shutil
import zipfile
from pathlib import Path

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback

from asnmpc.atomic import write_atomic, write_text_atomic
from asnmpc.errors import UserError, check_choice
from asnmpc.rl.records import MONITOR_HEADER_LINES

RESUME_ENTRY = "asnmpc_resume.json"  # an extra member of a checkpoint zip (SB3's loader reads only its own)
OPTIMIZER_ENTRY = "policy.optimizer.pth"  # the member of SB3's zip with the optimizer's state dict
CHECKPOINTS = {"last": "last.zip", "previous": "previous.zip"}  # train --resume RUN --from <key>


def save_model_atomic(model: PPO, path: Path, resume_state: dict | None = None) -> None:
    """Save the model (a zip) so that ``path`` is always a whole file; ``resume_state`` (JSON) goes into the same zip."""

    def write(tmp: Path) -> None:
        with open(tmp, "wb") as f:
            model.save(f)
        if resume_state is not None:
            with zipfile.ZipFile(tmp, "a") as z:
                z.writestr(RESUME_ENTRY, json.dumps(resume_state))

    write_atomic(path, write)


def save_policy_atomic(model: PPO, path: Path) -> None:
    """Save the model as ``save_model_atomic`` does, less Adam's moments (two thirds of the file): a policy kept to be
    evaluated or shipped (``evaluated/``, ``best.zip``, ``policy.zip``) is never resumed, which starts from
    ``checkpoints/``, and a training that starts from it (``ppo.init_policy``) takes its parameters only. ``PPO.load``
    reads it with a fresh optimizer."""
    saved = io.BytesIO()
    model.save(saved)
    fresh = io.BytesIO()
    torch.save({"state": {}, "param_groups": model.policy.optimizer.state_dict()["param_groups"]}, fresh)

    def write(tmp: Path) -> None:
        with zipfile.ZipFile(saved) as src, zipfile.ZipFile(tmp, "w") as dst:
            for info in src.infolist():
                dst.writestr(info, fresh.getvalue() if info.filename == OPTIMIZER_ENTRY else src.read(info))

    write_atomic(path, write)


def rng_state() -> dict:
    """The global generators a PPO update draws from: torch (actions), numpy (minibatches), Python's."""
    kind, keys, pos, has_gauss, gauss = np.random.get_state()
    version, internal, gauss_next = random.getstate()
    return {"torch": torch.get_rng_state().tolist(), "numpy": [kind, keys.tolist(), pos, has_gauss, gauss],
            "python": [version, list(internal), gauss_next]}


def set_rng_state(state: dict) -> None:
    torch.set_rng_state(torch.tensor(state["torch"], dtype=torch.uint8))
    kind, keys, pos, has_gauss, gauss = state["numpy"]
    np.random.set_state((kind, np.array(keys, dtype=np.uint32), pos, has_gauss, gauss))
    version, internal, gauss_next = state["python"]
    random.setstate((version, tuple(internal), gauss_next))


def read_resume_state(path: Path, remedy: str | None = None) -> dict | None:
    """The resume state saved in a checkpoint zip; None for a checkpoint written without one. A damaged zip is a
    ``UserError`` that names it and says what to do (``remedy``, by default a copy or a shipped agent)."""
    remedy = remedy or ("restore the run folder's checkpoint from a copy (git checkout for a committed one), or resume from a "
                        "shipped agent: asnmpc train --resume asnmpc/agents/<name>")
    try:
        with zipfile.ZipFile(path) as z:
            return json.loads(z.read(RESUME_ENTRY)) if RESUME_ENTRY in z.namelist() else None
    except (zipfile.BadZipFile, json.JSONDecodeError, UnicodeDecodeError, KeyError, EOFError) as e:
        raise UserError(f"checkpoint {path}: damaged ({e}); {remedy}") from None


def resume_checkpoint(folder: Path, which: str = "last") -> tuple[Path, dict | None] | None:
    """The checkpoint a resumed training starts from, with its resume state: ``checkpoints/last.zip`` or, with
    ``which="previous"``, the one saved before it, which then becomes ``last.zip`` again (a damaged ``last.zip`` is not
    kept). None when the training stopped before its first checkpoint. A missing or damaged one is a ``UserError``
    naming it; for a damaged ``last.zip`` it offers the previous one when there is one."""
    check_choice("--from", which, CHECKPOINTS)
    last, previous = (folder / "checkpoints" / CHECKPOINTS[k] for k in ("last", "previous"))
    offer = f"resume from the checkpoint before it: asnmpc train --resume {folder} --from previous" if previous.is_file() else None
    if which == "last":
        if not last.is_file():
            if offer:
                raise UserError(f"checkpoint {last}: missing; {offer}")
            return None
        return last, read_resume_state(last, offer)
    if not previous.is_file():
        raise UserError(f"--from previous: {previous} does not exist (a training keeps one from its second checkpoint on)")
    state = read_resume_state(previous)
    write_atomic(last, lambda p: shutil.copyfile(previous, p))
    if state is not None:
        write_state(folder, state["num_timesteps"])
    return last, state


def write_state(folder: Path, num_timesteps: int) -> None:
    """``checkpoints/state.json``: the step counter of the run's checkpoint, for people, scripts and ``agents status``."""
    write_text_atomic(folder / "checkpoints" / "state.json", json.dumps({"num_timesteps": num_timesteps}))


def episode_seed(seed: int, num_timesteps: int) -> int:
    """The seed of the episodes that start the rollout at ``num_timesteps`` (worker i adds i)."""
    return int(np.random.SeedSequence([seed, num_timesteps]).generate_state(1)[0] >> 1)


class FreshEpisodes(BaseCallback):
    """Starts every rollout with new episodes seeded by ``episode_seed(seed, num_timesteps)``.

    The episodes that were running are cut (PPO bootstraps their last step from the value function, as
    for a time limit), so nothing of the environments carries over a rollout boundary: a checkpoint
    taken there (the model, the optimizer and ``rng_state``) is the whole state of the training, and a
    resumed training repeats an uninterrupted one bit for bit.
    """

    def __init__(self, seed: int) -> None:
        super().__init__()
        self.seed = seed

    def _on_rollout_start(self) -> None:
        env = self.training_env
        env.seed(episode_seed(self.seed, int(self.num_timesteps)))
        self.model._last_obs = env.reset()
        self.model._last_episode_starts = np.ones((env.num_envs,), dtype=bool)

    def _on_step(self) -> bool:
        return True


class AtomicCheckpoint(BaseCallback):
    """The resumable checkpoint, ``checkpoints/last.zip``: policy, optimizer state and the random generators
    (``rng_state``) with the number of monitor rows written by then, saved atomically at the first rollout start
    after every ``every`` environment steps, and at the end. The one before it stays as ``previous.zip``, in case
    ``last.zip`` is damaged. The step counter is repeated in ``state.json`` for people and scripts."""

    def __init__(self, folder: Path, every: int, monitor: Path) -> None:
        super().__init__()
        self.folder, self.every, self.monitor = folder, every, monitor
        self._saved_block = -1

    def _on_training_start(self) -> None:
        # A new training saves at its first rollout start too: there is always a checkpoint to resume from.
        self._saved_block = self.num_timesteps // self.every if self.num_timesteps > 0 else -1

    def _on_rollout_start(self) -> None:
        if self.num_timesteps // self.every > self._saved_block:
            self.save()

    def _on_step(self) -> bool:
        return True

    def save(self) -> None:
        n = int(self.model.num_timesteps)
        rows = max(len(self.monitor.read_text().splitlines()) - MONITOR_HEADER_LINES, 0) if self.monitor.is_file() else 0
        last = self.folder / "checkpoints" / CHECKPOINTS["last"]
        if last.is_file():
            write_atomic(last.with_name(CHECKPOINTS["previous"]), lambda p: shutil.copyfile(last, p))
        save_model_atomic(self.model, last,
                          {"num_timesteps": n, "monitor_rows": rows, "rng": rng_state()})
        write_state(self.folder, n)
        self._saved_block = n // self.every


def _lines(path: Path) -> list[str]:
    """The lines of ``path`` with their own endings (a CSV writer's ``\\r\\n`` stays what it is)."""
    return path.read_bytes().decode().splitlines(keepends=True)


def _keep_rows(path: Path, column: str, up_to: int, header_lines: int = 1) -> None:
    """Drop the rows of the CSV ``path`` whose ``column`` exceeds ``up_to`` (atomically)."""
    if not path.is_file():
        return
    try:
        lines = _lines(path)
        col = next(csv.reader([lines[header_lines - 1]])).index(column) if len(lines) >= header_lines else 0
        kept = [ln for ln in lines[header_lines:] if float(next(csv.reader([ln]))[col]) <= up_to]
    except (ValueError, IndexError, UnicodeDecodeError, StopIteration):
        raise UserError(f"{path}: damaged, expected the CSV log asnmpc writes there, with a '{column}' column; restore it "
                        f"from a copy of the run folder (git checkout for a committed one)") from None
    write_text_atomic(path, "".join(lines[:header_lines] + kept))


def rewind_logs(folder: Path, state: dict) -> None:
    """Put the folder's logs back to the checkpoint ``state``: what was written after it is written again."""
    n = state["num_timesteps"]
    monitor = folder / "monitor.monitor.csv"
    if monitor.is_file():
        lines = _lines(monitor)
        write_text_atomic(monitor, "".join(lines[: MONITOR_HEADER_LINES + state["monitor_rows"]]))
    _keep_rows(folder / "eval.csv", "num_timesteps", n)
    progress, before = folder / "logs" / "progress.csv", folder / "logs" / f"progress.before-{n}.csv"
    if progress.is_file():  # SB3's CSV logger truncates its file: the earlier rows move aside
        if before.is_file():  # resumed from this checkpoint before: all the current rows come after it
            progress.unlink()
        else:
            _keep_rows(progress, "time/total_timesteps", n)
            os.replace(progress, before)
