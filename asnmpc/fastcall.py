"""Calling a casadi Function on numpy buffers without per-call conversion (about 0.1 us overhead)."""

from __future__ import annotations

import casadi as ca
import numpy as np


class FastCall:
    """Binds float64 numpy arrays to a Function's inputs and outputs once; ``__call__`` evaluates.

    ``args[i]`` and ``res[i]`` are the bound arrays (column-major casadi shapes, flattened); write inputs
    into ``args`` in place, read outputs from ``res`` after the call. Given ``args`` (one array per input, of
    its size), it binds those: two functions of the same inputs can share them.
    """

    def __init__(self, f: ca.Function, args: list[np.ndarray] | None = None) -> None:
        self.f = f
        sizes = [f.nnz_in(i) for i in range(f.n_in())]
        if args is not None and [a.size for a in args] != sizes:
            raise ValueError(f"{f.name()}: bound inputs of sizes {[a.size for a in args]}, expected {sizes}")
        self.args = args if args is not None else [np.zeros(n) for n in sizes]
        self.res = [np.zeros(f.nnz_out(i)) for i in range(f.n_out())]
        self._buf, self._eval = f.buffer()
        for i, a in enumerate(self.args):
            self._buf.set_arg(i, memoryview(a))
        for i, r in enumerate(self.res):
            self._buf.set_res(i, memoryview(r))

    def __call__(self) -> None:
        self._eval()
