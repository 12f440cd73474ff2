"""Signals held back while a step is written: ``interrupts_deferred``.

The recorder writes each completed step (metrics row, positions rows, step record) inside it, so
a Ctrl-C or SIGTERM takes effect once the step is whole on disk and counted, never in between.
"""

from __future__ import annotations

import os
import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager


@contextmanager
def interrupts_deferred() -> Iterator[None]:
    """Hold SIGINT and SIGTERM back (main thread only) while a step is written and counted.

    Without it a Ctrl-C landing in the ``fsync`` after a record was written whole would cut
    that record back, though it was already on disk for readers to see.  Blocking the signals
    in this thread is not enough: the process has other threads (Zenoh's, the alarm), the kernel
    may deliver the signal to one of them, and Python then runs its handler in the main thread
    anyway.  So the handlers themselves are swapped for one that only notes the signal, and the
    noted signal is handed to the original handler once the step is written."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    sigs = (signal.SIGINT, signal.SIGTERM)
    noted: list[int] = []
    handlers = {sig: signal.signal(sig, lambda signum, _frame: noted.append(signum))
                for sig in sigs}
    old = signal.pthread_sigmask(signal.SIG_BLOCK, set(sigs))
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)  # one blocked here arrives now: noted
        for sig, handler in handlers.items():
            signal.signal(sig, handler)
        if noted:
            _deliver(noted[0], handlers[noted[0]])


def _deliver(signum: int, handler) -> None:
    """Hand a signal noted during a deferred write to the handler that was in place."""
    if callable(handler):
        handler(signum, None)  # e.g. default_int_handler raises KeyboardInterrupt
    elif handler == signal.SIG_DFL:
        os.kill(os.getpid(), signum)  # its default action, now that the step is on disk


def caused_by_ctrl_c(exc: BaseException) -> bool:
    """Whether ``exc`` came of a KeyboardInterrupt: an extension module whose import is
    interrupted raises ``ImportError("initialization failed")`` from it (pybind11's
    ``raise_from``; seen in CI, a Ctrl-C 1.2 s into ``covtrack run``)."""
    seen: set[int] = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return True
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False
