"""The connection to Ray, shared by the sweeps (``eval``/``ablate --executor ray``) and the training workers."""

from __future__ import annotations

import logging
from types import ModuleType

from asnmpc.errors import UserError


def connect_ray(address: str | None = None) -> ModuleType:
    """The ``ray`` module, connected to the cluster at ``address`` (None: a local Ray started here, or the one
    this process already joined). Every worker process runs one BLAS/OpenMP thread; Ray's own log says
    warnings only, so that a user's mistake stays one line."""
    try:
        import ray
    except ImportError:
        raise UserError("--executor ray needs Ray: pip install 'asnmpc[ray]'") from None
    if not ray.is_initialized():
        ray.init(address=address, runtime_env={"env_vars": {"OMP_NUM_THREADS": "1"}}, logging_level=logging.WARNING)
    return ray
