"""When a process stops: SIGTERM / SIGINT, and the parent that started it going away.

Every long-running loop (``runtime.loop.serve``, ``runtime.router.run_router``) polls the two
checks here between blocking waits: :func:`record_stop_signals` turns SIGTERM / SIGINT into an
entry of a list the loop looks at, and :func:`parent_gone` tells a child whose parent died (it
has been re-parented) that it is an orphan.  The supervisor's own foreground run instead turns
SIGTERM into ``KeyboardInterrupt`` (:func:`sigterm_as_interrupt`), so its ``finally`` blocks
shut the children down as for Ctrl-C.
"""

from __future__ import annotations

import os
import signal
import threading
from collections.abc import Callable

STOP_SIGNALS = (signal.SIGTERM, signal.SIGINT)

# How long a process waits for a vanished peer to come back before it counts it as gone: a
# robot for its supervisor's token, the supervisor for its connection to the router.  A pause of
# a few seconds (Ctrl-Z then ``fg``, a stalled VM) makes the tokens vanish after the Zenoh lease
# and come back on reconnection; a death seen otherwise (an exit seen by waitpid, a parent gone)
# is acted on at once.  docs/faults.md, "Pauses and the loss of the router or the supervisor".
OUTAGE_S = 10.0


def record_stop_signals() -> tuple[list[int], Callable[[], None]]:
    """Append each SIGTERM / SIGINT to a list; return it and a function restoring the old handlers.

    The handler only appends: setting a threading.Event from a signal handler can deadlock with
    the main thread's own wait on it.  Only the main thread may set handlers; elsewhere nothing
    is installed and the list stays empty.
    """
    flag: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        return flag, lambda: None

    def handler(signum: int, _frame: object) -> None:
        flag.append(signum)

    old = {sig: signal.signal(sig, handler) for sig in STOP_SIGNALS}

    def restore() -> None:
        for sig, previous in old.items():
            signal.signal(sig, previous)

    return flag, restore


def parent_gone(parent: int | None) -> bool:
    """True if ``parent`` (a pid, None: not watched) is no longer this process's parent."""
    return parent is not None and os.getppid() != parent


def sigterm_as_interrupt() -> None:
    """From now on SIGTERM raises KeyboardInterrupt in the main thread, as Ctrl-C does."""

    def interrupt(_signum: int, _frame: object) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, interrupt)
