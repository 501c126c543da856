"""The one exception type for a user's mistake: the CLI prints it as one line and exits non-zero; and the reading of
the JSON files the tool writes and reads back, where a damaged one is such a line."""

from __future__ import annotations

import errno
import json
import os
from pathlib import Path
from typing import Any


class UserError(Exception):
    """Bad input from the user (a file, a config value, a name): message names the thing and what was expected."""


class WorkerLost(UserError):
    """An environment worker died (its process killed, its node lost): the training stops with one line that
    says where it can be resumed from."""


FULL = (errno.ENOSPC, errno.EDQUOT, errno.EFBIG)  # no space left, the quota, the file-size limit


class DiskFull(UserError):
    """A file could not be written because the disk, the quota or the file-size limit is full: not the user's mistake,
    but theirs to fix, so it ends the command as one line; the file that was there before is kept."""


def disk_full(path: Path | str | None, error: OSError) -> DiskFull:
    """The ``DiskFull`` for ``error`` (one of ``FULL``) while writing ``path``."""
    return DiskFull(f"{path or 'a file'}: not written ({os.strerror(error.errno)}); any earlier "
                    f"version of it is intact: free space, then run the command again (train, eval and ablate: with --resume)")


class Interrupted(Exception):
    """The user stopped a command (Ctrl-C, SIGTERM): the CLI prints how to continue as one line and exits 130."""


def check_choice(name: str, value: object, choices) -> None:
    """Raise a ``UserError`` naming ``name`` and its ``choices`` unless ``value`` is one of them."""
    if value not in choices:
        raise UserError(f"{name}: expected one of {', '.join(map(str, choices))}, got '{value}'")


def read_json(path: Path, expected: str) -> Any:
    """The JSON in ``path``; a file that is not valid JSON (truncated, overwritten) or has no key ``expected`` of a
    JSON object is a ``UserError`` naming it."""
    try:
        data = json.loads(Path(path).read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise UserError(f"{path}: damaged, not valid JSON ({e}); expected the file asnmpc wrote there") from None
    if not isinstance(data, dict) or expected not in data:
        raise UserError(f"{path}: damaged, expected a JSON object with '{expected}'")
    return data
