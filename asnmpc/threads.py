"""One BLAS/OpenMP thread per process: solver workers share the cores, they do not oversubscribe them."""

import os


def single_thread() -> None:
    """Pin numerical libraries of this process (and its children) to one thread."""
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = "1"
    try:
        import torch
    except ImportError:
        return
    torch.set_num_threads(1)
