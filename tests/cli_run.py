"""``asnmpc`` in a subprocess, as a user runs it (the tests' one way to call the command line): run to its end, or
started in its own process group for a test to signal."""

from __future__ import annotations

import subprocess
import sys

# A study of 10 short jobs on two tracks: the quick ablate, with the two controllers that need no agent.
QUICK_ABLATE = ("ablate", "--quick", "--controller", "nmpc", "--controller", "ssnmpc", "sim.duration_s=2")


def run_cli(*args: str, cwd=None, timeout: float = 900) -> subprocess.CompletedProcess:
    """Run ``python -m asnmpc.cli ARGS``; its exit code, stdout and stderr come back as text."""
    return subprocess.run([sys.executable, "-m", "asnmpc.cli", *args], capture_output=True, text=True, cwd=cwd, timeout=timeout)


def start_cli(*args: str, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, text: bool = False) -> subprocess.Popen:
    """Start ``python -m asnmpc.cli ARGS`` in a new session (its own process group, as a terminal's job)."""
    return subprocess.Popen([sys.executable, "-m", "asnmpc.cli", *args], stdout=stdout, stderr=stderr, text=text, start_new_session=True)
