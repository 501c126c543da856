"""How a command stops on Ctrl-C or SIGTERM: the main process raises ``KeyboardInterrupt`` for both and
stops its workers itself; a worker leaves the two signals to it.

A terminal's Ctrl-C reaches every process of the foreground group, and ``kill -TERM -<pgid>`` every
process of a group: were the workers to handle them too, each would print its own traceback and a
parent that closes its workers would find them dead.
"""

from __future__ import annotations

import multiprocessing
import signal


def _interrupt(signum, frame) -> None:
    raise KeyboardInterrupt


def interrupt_on_sigterm() -> None:
    """In the main process: SIGTERM stops a command the way Ctrl-C does."""
    signal.signal(signal.SIGTERM, _interrupt)


def leave_signals_to_parent(terminable: bool) -> None:
    """In a worker: ignore Ctrl-C; SIGTERM ends it at once if ``terminable`` (the parent's
    ``stop_children``), else it is ignored as well (a parent that closes its workers over their pipes)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL if terminable else signal.SIG_IGN)


def stop_children(timeout_s: float = 10.0) -> None:
    """Terminate this process's live child processes (the workers of a process pool) and reap them."""
    children = multiprocessing.active_children()
    for p in children:
        p.terminate()
    for p in children:
        p.join(timeout_s)
