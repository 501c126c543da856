"""The environment workers as Ray actors (``train``/``bench --rl --executor ray``) on a local Ray: the same
seeds give the local executor's rollouts and policy, and a worker that dies stops the training with one
error line and a checkpoint that ``--resume`` continues from."""

from __future__ import annotations

import functools
import json
import os
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
import torch
from cli_run import run_cli, start_cli

ray = pytest.importorskip("ray")

TINY = ["ppo.n_steps=8", "ppo.batch_size=4", "ppo.n_epochs=2", "rl.time_limit_s=3", "sim.duration_s=6", "controller.mpc.N=12",
        "controller.mpc.n_u=8"]


@pytest.fixture
def local_ray():
    from asnmpc.cluster import connect_ray

    yield connect_ray(None)
    ray.shutdown()


def _train(folder: Path, executor: str):
    from asnmpc.experiments.config import compose_config
    from asnmpc.experiments.env_factory import build_env, rl_overrides
    from asnmpc.experiments.train import ppo_kwargs
    from asnmpc.rl.ppo import train

    cfg, _ = compose_config(rl_overrides(TINY))
    return train(folder, functools.partial(build_env, cfg), 2, 32, ppo_kwargs(cfg), 7, 16, 0, show=False, executor=executor)


@pytest.mark.ray  # about 1.5-3 min on 2 cores, most of it Ray's start-up: run with -m ray
def test_ray_workers_give_the_local_rollouts_and_policy(tmp_path, local_ray):
    local, remote = _train(tmp_path / "local", "local"), _train(tmp_path / "ray", "ray")
    a, b = local.rollout_buffer, remote.rollout_buffer
    assert a.observations.shape == (16, local.observation_space.shape[0])  # the last rollout, flattened by its update
    for name in ("observations", "actions", "rewards", "episode_starts"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert np.ptp(a.rewards) > 0  # the rollout did something
    for key, val in local.policy.state_dict().items():
        assert torch.equal(remote.policy.state_dict()[key], val), key
    episodes = [(f / "monitor.monitor.csv").read_text().splitlines()[2:] for f in (tmp_path / "local", tmp_path / "ray")]
    assert len(episodes[0]) >= 4
    assert [r.rsplit(",", 1)[0] for r in episodes[0]] == [r.rsplit(",", 1)[0] for r in episodes[1]]  # wall-clock column aside


def _descendants(pid: int) -> list[int]:
    """The processes below ``pid`` (from /proc)."""
    children: dict[int, list[int]] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        children.setdefault(int(fields[1]), []).append(int(stat.parent.name))
    out, todo = [], [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            out.append(c)
            todo.append(c)
    return out


def _env_workers(pid: int) -> list[int]:
    found = []
    for p in _descendants(pid):
        try:
            if b"ray::EnvWorker" in Path(f"/proc/{p}/cmdline").read_bytes():
                found.append(p)
        except OSError:
            continue
    return found


@pytest.mark.ray
def test_a_killed_ray_worker_stops_the_training_with_a_checkpoint_to_resume(tmp_path):
    # No --n-envs: one worker per CPU of the (local) cluster.
    args = ["train", "--executor", "ray", "--steps", "100000", *TINY, "ppo.checkpoint_every=16", "ppo.eval_every=0", f"paths.runs_dir={tmp_path}"]
    proc = start_cli(*args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        state = lambda: next(iter(tmp_path.glob("train/*/checkpoints/state.json")), None)  # noqa: E731
        t0 = time.monotonic()
        while not (state() is not None and json.loads(state().read_text())["num_timesteps"] >= 16 and _env_workers(proc.pid)):
            assert proc.poll() is None, proc.stderr.read()
            assert time.monotonic() - t0 < 300
            time.sleep(0.1)
        workers = _env_workers(proc.pid)
        os.kill(workers[0], signal.SIGKILL)
        _, err = proc.communicate(timeout=120)  # it ends: no hang on the dead worker
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 2 and "Traceback" not in err
    (line,) = [ln for ln in err.splitlines() if ln.startswith("error:")]
    folder = state().parent.parent
    assert json.loads((folder / "train.json").read_text())["n_envs"] == len(workers)
    at = json.loads(state().read_text())["num_timesteps"]
    assert "environment worker" in line and "died" in line and f"checkpoint at step {at}" in line and f"--resume {folder}" in line
    r = run_cli("train", "--resume", str(folder), "--steps", str(at + 16), timeout=600)
    assert r.returncode == 0, r.stderr
    assert json.loads(state().read_text())["num_timesteps"] == at + 16 and (folder / "policy.zip").is_file()


@pytest.mark.ray
def test_bench_rl_times_the_ray_workers_beside_the_local_ones(tmp_path):
    import pandas as pd

    r = run_cli("bench", "--rl", "--executor", "ray", "--rl-steps", "2", "rl.time_limit_s=5", "controller.mpc.N=12", "controller.mpc.n_u=8",
                "--out", str(tmp_path / "rl.csv"), f"paths.runs_dir={tmp_path}", timeout=600)
    assert r.returncode == 0, r.stderr
    table = pd.read_csv(tmp_path / "rl.csv")
    assert list(zip(table.executor, table.workers)) == [("local", 1), ("local", 2), ("ray", 1), ("ray", 2)]
    local = table[table.executor == "local"].env_steps_per_s.to_numpy()
    np.testing.assert_allclose(table.vs_local, table.env_steps_per_s / np.tile(local, 2))
    assert (table.env_steps_per_s > 0).all()
