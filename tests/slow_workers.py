"""A PPO training on two forked workers whose second answers each step ``DELAY_S`` after the first, stopped by
SIGTERM to itself ``SIGNAL_AFTER_S`` into it (``test_resume``). The parent then sits in its read of the second
worker's reply, the first one's already read: the instant at which a signal raised there hung the close.

Run as ``python slow_workers.py FOLDER [--eval]``; with ``--eval`` the signal comes during the evaluation that
precedes a new training's first step. Prints the seconds from the signal to the end and the workers left.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
import threading
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

from asnmpc.rl.ppo import train
from asnmpc.signals import interrupt_on_sigterm

DELAY_S = 0.3
SIGNAL_AFTER_S = 5.0
EPISODE_STEPS = 200  # an evaluation episode: a minute of steps, much longer than the wait allowed after the signal


class SlowEnv(gym.Env):
    """A one-state env; a worker that is not the first of its vector env (processes are named in creation order:
    ForkProcess-1 and -2 train, -3 and -4 evaluate) waits ``DELAY_S`` in each step."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def __init__(self) -> None:
        name = multiprocessing.current_process().name
        if not name.startswith("ForkProcess-"):  # else every worker would wait alike and the test would reproduce nothing
            raise RuntimeError(f"expected a forked worker named ForkProcess-N, got {name!r}")
        self.delay_s = 0.0 if name in ("ForkProcess-1", "ForkProcess-3") else DELAY_S
        self.t = 0

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.zeros(1, np.float32), {}

    def step(self, action):
        time.sleep(self.delay_s)
        self.t += 1
        return np.zeros(1, np.float32), 0.0, False, self.t >= EPISODE_STEPS, {}


def main(folder: Path, with_eval: bool) -> None:
    sent = []
    timer = threading.Timer(SIGNAL_AFTER_S, lambda: (sent.append(time.monotonic()), os.kill(os.getpid(), signal.SIGTERM)))
    interrupt_on_sigterm()  # as the CLI's main does
    timer.start()
    try:
        train(folder, SlowEnv, 2, 10_000, {"n_steps": 8, "batch_size": 8, "n_epochs": 1}, 0, 16, 16 if with_eval else 0,
              [SlowEnv, SlowEnv], show=False)
    except KeyboardInterrupt:
        print(f"stopped {time.monotonic() - sent[0]:.2f} s after the signal; workers left: {len(multiprocessing.active_children())}")


if __name__ == "__main__":
    main(Path(sys.argv[1]), "--eval" in sys.argv[2:])
