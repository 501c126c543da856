"""How a command stops on Ctrl-C or SIGTERM: the main process raises ``KeyboardInterrupt`` for both and
stops its workers itself; a worker leaves the two signals to it.

A terminal's Ctrl-C reaches every process of the foreground group, and ``kill -TERM -<pgid>`` every
process of a group: were the workers to handle them too, each would print its own traceback and a
parent that closes its workers would find them dead.

A parent that talks to its workers over pipes (a training's environment workers) must not raise in the
middle of that talk: between the replies of two workers, a closing SB3 ``SubprocVecEnv`` waits again for
the reply it has already read, forever. Such a parent defers the signals (``deferred_stop``) and raises
``KeyboardInterrupt`` itself where no message is half sent or half read (``StopRequest.check``).
"""

from __future__ import annotations

import multiprocessing
import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager


def _interrupt(signum, frame) -> None:
    raise KeyboardInterrupt


def interrupt_on_sigterm() -> None:
    """In the main process: SIGTERM stops a command the way Ctrl-C does."""
    signal.signal(signal.SIGTERM, _interrupt)


class StopRequest:
    """Whether Ctrl-C or SIGTERM came during a ``deferred_stop``; a second one raises at once, as outside it."""

    def __init__(self) -> None:
        self.asked = False

    def ask(self, signum, frame) -> None:
        if self.asked:
            _interrupt(signum, frame)
        self.asked = True

    def check(self) -> None:
        """Raise ``KeyboardInterrupt`` if a stop was asked for: call it where stopping is safe."""
        if self.asked:
            raise KeyboardInterrupt


@contextmanager
def deferred_stop() -> Iterator[StopRequest]:
    """Within: Ctrl-C and SIGTERM only ask to stop (``StopRequest``); the handlers before it come back after it.
    Outside the main thread, where no handler can be set, nothing is deferred."""
    request = StopRequest()
    if threading.current_thread() is not threading.main_thread():
        yield request
        return
    before = {s: signal.signal(s, request.ask) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield request
    finally:
        for s, handler in before.items():
            signal.signal(s, handler)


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
