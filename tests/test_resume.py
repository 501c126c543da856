"""Interrupted work: a killed ablate resumes to the same tables as an uninterrupted run with the same
seeds (which also shows that a seed fixes runs.csv bit for bit, timing aside), and a killed training
resumes from its last checkpoint to the policy of an uninterrupted training, bit for bit."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
from cli_run import QUICK_ABLATE, run_cli, start_cli

TIMING = ["solve_ms_mean", "solve_ms_p99"]


def _signal_when(proc: subprocess.Popen, ready, signum: int, settle_s: float = 0.0, timeout_s: float = 600.0) -> float:
    """Send ``signum`` to the process group of ``proc`` ``settle_s`` after ``ready()`` holds (it must not have
    finished by then); returns the monotonic time of the signal."""
    t0 = time.monotonic()
    while not ready():
        assert proc.poll() is None, "the run finished before it could be interrupted"
        assert time.monotonic() - t0 < timeout_s
        time.sleep(0.05)
    time.sleep(settle_s)
    assert proc.poll() is None, "the run finished before it could be interrupted"
    os.killpg(proc.pid, signum)
    return time.monotonic()


def _kill_when(proc: subprocess.Popen, ready) -> None:
    """SIGKILL the process group of ``proc`` once ``ready()`` holds, and reap it."""
    _signal_when(proc, ready, signal.SIGKILL)
    proc.wait()


def test_a_killed_ablate_resumes_to_the_same_tables(quick_ablate, tmp_path):
    ref_folder = quick_ablate
    root = tmp_path / "b"
    proc = start_cli(*QUICK_ABLATE, f"paths.runs_dir={root}")
    _kill_when(proc, lambda: len(list(root.glob("ablate/*/jobs/*/summary.json"))) >= 2)
    (folder,) = (root / "ablate").iterdir()
    assert not (folder / "runs.csv").exists()
    done = len(list(folder.glob("jobs/*/summary.json")))
    r = run_cli(*QUICK_ABLATE, "--resume", str(folder))
    assert r.returncode == 0, r.stderr
    assert len(list(folder.glob("jobs/*/summary.json"))) == len(list(ref_folder.glob("jobs/*/summary.json"))) > done
    a, b = (pd.read_csv(f / "runs.csv").drop(columns=TIMING) for f in (ref_folder, folder))
    pd.testing.assert_frame_equal(a, b)
    # The same study with other options is refused rather than mixed into the folder.
    other = run_cli(*QUICK_ABLATE[:-1], "sim.duration_s=3", "--resume", str(folder))
    assert other.returncode == 2 and "another study" in other.stderr


def _params(path):
    from stable_baselines3 import PPO

    model = PPO.load(str(path), device="cpu")
    return model, {**model.policy.state_dict(), **{f"adam.{k}": v for k, v in _flat(model.policy.optimizer.state_dict()["state"])}}


def _flat(state: dict):
    for i, moments in state.items():
        for name, val in moments.items():
            yield f"{i}.{name}", val


def test_a_killed_training_resumes_to_the_uninterrupted_policy(tmp_path):
    import torch

    tiny = ["--n-envs", "1", "--steps", "40", "ppo.n_steps=8", "ppo.batch_size=4", "ppo.n_epochs=2", "ppo.checkpoint_every=8",
            "ppo.eval_every=16", "ppo.eval_episodes=1", "rl.time_limit_s=3", "sim.duration_s=6", "controller.mpc.N=12",
            "controller.mpc.n_u=8"]
    ref = run_cli("train", *tiny, f"paths.runs_dir={tmp_path / 'a'}")
    assert ref.returncode == 0, ref.stderr
    (ref_folder,) = (tmp_path / "a" / "train").iterdir()

    root = tmp_path / "b"
    proc = start_cli("train", *tiny, f"paths.runs_dir={root}")
    state = lambda: next(iter(root.glob("train/*/checkpoints/state.json")), None)  # noqa: E731
    _kill_when(proc, lambda: state() is not None and json.loads(state().read_text())["num_timesteps"] >= 16)
    folder = state().parent.parent
    assert not (folder / "policy.zip").exists()
    at_kill = json.loads(state().read_text())["num_timesteps"]
    checkpoint, _ = _params(folder / "checkpoints" / "last.zip")
    assert checkpoint.num_timesteps == at_kill and checkpoint.policy.optimizer.state_dict()["state"]  # Adam's moments are kept
    r = run_cli("train", "--resume", str(folder))
    assert r.returncode == 0, r.stderr
    assert json.loads(state().read_text())["num_timesteps"] == 40

    # The same network and optimizer state, bit for bit, as the training that was never interrupted ...
    (model, resumed), (_, uninterrupted) = (_params(f / "checkpoints" / "last.zip") for f in (folder, ref_folder))
    assert model.num_timesteps == 40 and resumed.keys() == uninterrupted.keys() and any(k.startswith("adam.") for k in resumed)
    for key, val in uninterrupted.items():
        assert torch.equal(resumed[key], val), key
    # ... whose final policy.zip holds that network without Adam's moments, in less than half the checkpoint's bytes ...
    final, network = _params(folder / "policy.zip")
    assert final.policy.optimizer.state_dict()["state"] == {} and network.keys() == final.policy.state_dict().keys()
    assert all(torch.equal(network[k], resumed[k]) for k in network)
    assert (folder / "policy.zip").stat().st_size < (folder / "checkpoints" / "last.zip").stat().st_size / 2
    # ... and the same logs: episodes (wall-clock column aside) and evaluations, none twice.
    episodes = [pd.read_csv(f / "monitor.monitor.csv", skiprows=1).drop(columns="t") for f in (ref_folder, folder)]
    assert len(episodes[0]) >= 8
    pd.testing.assert_frame_equal(*episodes)
    pd.testing.assert_frame_equal(pd.read_csv(ref_folder / "eval.csv"), pd.read_csv(folder / "eval.csv"))
    progress_before = pd.read_csv(folder / "logs" / f"progress.before-{at_kill}.csv")
    assert progress_before["time/total_timesteps"].max() <= at_kill
    assert pd.read_csv(folder / "logs" / "progress.csv")["time/total_timesteps"].min() > at_kill


def _stop_with_sigterm(args: list[str], ready, stderr_file, settle_s: float = 0.0) -> tuple[int, float]:
    """Start the CLI with ``args`` in its own process group, send SIGTERM to the whole group (as ``kill -TERM
    -<pgid>`` does) ``settle_s`` after ``ready()`` holds; (exit code, seconds from the signal to the exit).
    Asserts that no process of the group is left."""
    with open(stderr_file, "w") as err:
        proc = start_cli(*args, stderr=err)
        t_signal = _signal_when(proc, ready, signal.SIGTERM, settle_s)
        rc = proc.wait(timeout=120)
        waited = time.monotonic() - t_signal
    time.sleep(0.5)
    try:
        os.killpg(proc.pid, 0)
        raise AssertionError("a worker of the stopped command is still running")
    except ProcessLookupError:
        pass
    return rc, waited


@pytest.mark.parametrize("n_envs", [1, 2])
def test_a_training_stopped_by_sigterm_says_where_to_continue(tmp_path, n_envs):
    """In this process or in two worker processes, which the trainer closes: no traceback, and the one line
    names the checkpoint's step and the command that continues from it."""
    tiny = ["train", "--n-envs", str(n_envs), "--steps", "400", "ppo.n_steps=8", "ppo.batch_size=8", "ppo.n_epochs=1", "ppo.checkpoint_every=16",
            "ppo.eval_every=0", "rl.time_limit_s=3", "sim.duration_s=6", "controller.mpc.N=12", "controller.mpc.n_u=8", f"paths.runs_dir={tmp_path}"]
    state = lambda: next(iter(tmp_path.glob("train/*/checkpoints/state.json")), None)  # noqa: E731
    rc, _ = _stop_with_sigterm(tiny, lambda: state() is not None and json.loads(state().read_text())["num_timesteps"] >= 16, tmp_path / "err")
    stderr = (tmp_path / "err").read_text()
    folder, steps = state().parent.parent, json.loads(state().read_text())["num_timesteps"]
    assert rc == 130, stderr
    assert "Traceback" not in stderr
    assert f"checkpoint at step {steps} with asnmpc train --resume {folder}" in stderr.splitlines()[-1]


def test_an_eval_stopped_by_sigterm_ends_its_running_jobs_and_says_how_to_finish(tmp_path):
    """Jobs of a 110 s closed loop (tens of seconds each) on two pool workers: the command ends within seconds of
    the signal, not when its running jobs would, and names the folder to resume."""
    args = ["eval", "--track", "modena", "--controller", "ssnmpc", "--seeds", "4", "--workers", "2", f"paths.runs_dir={tmp_path}"]
    rc, waited = _stop_with_sigterm(args, lambda: any(tmp_path.glob("eval/*/plan.json")), tmp_path / "err", settle_s=3.0)
    stderr = (tmp_path / "err").read_text()
    (folder,) = (tmp_path / "eval").iterdir()
    assert rc == 130, stderr
    assert "Traceback" not in stderr and not (folder / "runs.csv").exists()
    assert waited < 10.0
    assert f"of 4 jobs finished in {folder}: run the rest with asnmpc eval --resume {folder}" in stderr.splitlines()[-1]


@pytest.mark.parametrize("during", ["rollout", "evaluation"])
def test_a_signal_between_two_workers_replies_stops_the_training_at_the_step(tmp_path, during):
    """SIGTERM while the trainer waits for its second worker's reply, the first one's read (``slow_workers``): the
    training stops after that step, its workers closed, within a second or two; it does not wait on forever."""
    script = Path(__file__).with_name("slow_workers.py")
    args = [sys.executable, str(script), str(tmp_path / "run"), *(["--eval"] if during == "evaluation" else [])]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        out, err = proc.communicate(timeout=90)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        raise AssertionError("the stopped training hung") from None
    assert proc.returncode == 0, err
    seconds, left = re.fullmatch(r"stopped (\S+) s after the signal; workers left: (\d+)", out.strip()).groups()
    assert float(seconds) < 5.0 and int(left) == 0


def test_a_deferred_stop_asks_on_the_first_signal_and_interrupts_on_the_second():
    from asnmpc.signals import deferred_stop

    before = signal.getsignal(signal.SIGTERM)
    with deferred_stop() as stop:
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.1)  # the handler has run: nothing raised
        assert stop.asked
        with pytest.raises(KeyboardInterrupt):
            stop.check()
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.1)
    assert signal.getsignal(signal.SIGTERM) is before
