"""Holding SIGINT and SIGTERM back around steps that must not be cut apart."""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager

__all__ = ["signals_deferred"]


@contextmanager
def signals_deferred() -> Iterator[None]:
    """Hold SIGINT and SIGTERM back for a few steps that must not be cut apart.

    Two holds, because a signal reaches Python code in two ways. The signals are
    blocked in this thread, so no system call of the block is interrupted. And in
    the main thread the Python handlers (KeyboardInterrupt, lipgl's SIGTERM) are
    swapped for ones that only take note: blocking alone is not enough once other
    threads exist (llvmpipe's, the video encoder), since the signal is then
    delivered to one of them and Python still raises it in the main thread at the
    next bytecode. A signal taken note of is raised, by its own handler, as the
    block ends.
    """
    wanted = (signal.SIGINT, signal.SIGTERM)
    caught: list[tuple[int, object]] = []
    held: dict[int, Callable] = {}
    if threading.current_thread() is threading.main_thread():
        for sig in wanted:
            handler = signal.getsignal(sig)
            if callable(handler):  # a Python handler; SIG_IGN / SIG_DFL need no hold
                held[sig] = handler
                signal.signal(sig, lambda signum, frame: caught.append((signum, frame)))
    try:
        old_mask = signal.pthread_sigmask(signal.SIG_BLOCK, wanted)
    except (AttributeError, OSError, ValueError):  # no pthread_sigmask here
        old_mask = None
    try:
        yield
    finally:
        if old_mask is not None:
            signal.pthread_sigmask(signal.SIG_SETMASK, old_mask)
        for sig, handler in held.items():
            signal.signal(sig, handler)
        if caught:
            signum, frame = caught[0]
            held[signum](signum, frame)
