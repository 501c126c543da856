"""One BLAS/OpenMP thread per process: solver workers share the cores, they do not oversubscribe them.

The environment variables only take effect before numpy (OpenBLAS) is first imported, so the CLI
pins them at start-up; forked workers inherit the single-threaded BLAS. Measured with
``asnmpc bench --rl``: 2 workers ran at 2.19 env steps/s with 2-thread BLAS and 7.87 with 1 thread.
"""

import os

THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def pin_blas_env() -> None:
    """Ask numerical libraries not yet loaded for one thread (unless the user set otherwise)."""
    for var in THREAD_VARS:
        os.environ.setdefault(var, "1")


def single_thread() -> None:
    """One thread in this process and its children, torch included."""
    for var in THREAD_VARS:
        os.environ[var] = "1"
    try:
        import torch
    except ImportError:
        return
    torch.set_num_threads(1)
