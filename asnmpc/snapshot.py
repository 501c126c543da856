"""Saving and restoring the mutable state of the closed loop's parts (``ClosedLoop.snapshot``).

A part names the attributes that decide its future in ``STATE``; ``Stateful`` copies them out into a plain,
picklable dict and back. Arrays go back in place, so buffers that compiled code holds pointers to stay valid,
and every value is copied both ways, so one snapshot can be restored any number of times.
"""

from __future__ import annotations

import copy
from typing import Any, ClassVar

import numpy as np


def capture(obj: object, names: tuple[str, ...]) -> dict[str, Any]:
    """Copies of ``obj``'s attributes ``names``."""
    return {name: copy.deepcopy(getattr(obj, name)) for name in names}


def put_back(obj: object, state: dict[str, Any]) -> None:
    """Set ``obj``'s attributes from ``capture``'s dict: an array of the same shape and type is written in place."""
    for name, value in state.items():
        current = getattr(obj, name, None)
        if isinstance(current, np.ndarray) and isinstance(value, np.ndarray) and current.shape == value.shape and current.dtype == value.dtype:
            current[...] = value
        else:
            setattr(obj, name, copy.deepcopy(value))


class Stateful:
    """``snapshot`` and ``restore`` of the attributes in ``STATE``; a part with parts of its own extends both."""

    STATE: ClassVar[tuple[str, ...]] = ()

    def snapshot(self) -> dict[str, Any]:
        return capture(self, self.STATE)

    def restore(self, snap: dict[str, Any]) -> None:
        put_back(self, {name: snap[name] for name in self.STATE})
