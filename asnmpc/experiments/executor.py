"""Where jobs run: a local process pool (default), Ray tasks, or Slurm through submitit.

Each backend maps a picklable function over job arguments and yields results as they finish. Hydra's
launchers do not run under the compose API, so these are thin wrappers over the engines themselves.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool

from asnmpc.cluster import connect_ray
from asnmpc.errors import UserError, WorkerLost
from asnmpc.signals import leave_signals_to_parent, stop_children
from asnmpc.threads import single_thread

EXECUTORS = ("local", "ray", "slurm")


def check_executor(executor: str) -> None:
    if executor not in EXECUTORS:
        raise UserError(f"unknown executor '{executor}' (known: {', '.join(EXECUTORS)})")


def run_all(fn: Callable, args: Iterable[tuple], executor: str = "local", workers: int | None = None, address: str | None = None) -> Iterator:
    """Yield ``fn(*a)`` for each ``a`` in ``args`` as the jobs finish. Whatever ends it early (a job's error, Ctrl-C,
    a worker that died: ``WorkerLost``), the local pool's running jobs end with their workers and the others never start."""
    args = list(args)
    if not args:
        return
    if executor == "local":
        workers = workers or os.cpu_count() or 1
        if workers == 1:
            for a in args:
                yield fn(*a)
            return
        with ProcessPoolExecutor(max_workers=workers, initializer=_pool_worker) as pool:
            futures = [pool.submit(fn, *a) for a in args]
            try:
                for f in as_completed(futures):
                    yield f.result()
            except BaseException as e:
                stop_children()
                pool.shutdown(cancel_futures=True)
                if isinstance(e, BrokenProcessPool):
                    raise WorkerLost("a job's worker process died (killed, or out of memory)") from None
                raise
    elif executor == "ray":
        ray = connect_ray(address)
        remote = ray.remote(num_cpus=1)(fn)
        pending = [remote.remote(*a) for a in args]
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            yield ray.get(done[0])
    elif executor == "slurm":
        try:
            import submitit
        except ImportError:
            raise UserError("--executor slurm needs submitit: pip install 'asnmpc[slurm]'") from None
        ex = submitit.AutoExecutor(folder=os.environ.get("ASNMPC_SLURM_LOGS", "slurm-logs"))
        ex.update_parameters(cpus_per_task=1, timeout_min=60)
        jobs = [ex.submit(fn, *a) for a in args]
        for j in jobs:
            yield j.result()
    else:
        raise UserError(f"unknown executor '{executor}' (known: {', '.join(EXECUTORS)})")


def _pool_worker() -> None:
    """A local pool worker: one solver thread; Ctrl-C and SIGTERM are the parent's (``asnmpc.signals``)."""
    leave_signals_to_parent(terminable=True)  # first: importing torch takes seconds
    single_thread()
