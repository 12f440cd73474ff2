"""When a process stops: SIGTERM / SIGINT, and the parent that started it going away.

Every long-running loop (``runtime.loop.serve``, ``runtime.router.run_router``) polls the two
checks here between blocking waits: :func:`record_stop_signals` turns SIGTERM / SIGINT into an
entry of a list the loop looks at, and :func:`parent_gone` tells a child whose parent died (it
has been re-parented) that it is an orphan.  The supervisor's own foreground run instead turns
SIGTERM into ``KeyboardInterrupt`` (:func:`sigterm_as_interrupt`), so its ``finally`` blocks
shut the children down as for Ctrl-C; :func:`interruptible` keeps a blocking native call from
holding a Ctrl-C back, and :func:`quiet_interrupts` keeps a second one from cutting the shutdown.
"""

from __future__ import annotations

import os
import signal
import threading
from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager, ExitStack, contextmanager, suppress

STOP_SIGNALS = (signal.SIGTERM, signal.SIGINT)

# How long a process waits for a vanished peer to come back before it counts it as gone: a
# robot for its supervisor's token, the supervisor for its connection to the router.  A pause of
# a few seconds (Ctrl-Z then ``fg``, a stalled VM) makes the tokens vanish after the Zenoh lease
# and come back on reconnection; a death seen otherwise (an exit seen by waitpid, a parent gone)
# is acted on at once.  docs/faults.md, "Pauses and the loss of the router or the supervisor".
OUTAGE_S = 10.0
# A robot waits longer for its supervisor than the supervisor waits for the router, so that after
# an outage too long to wait out the supervisor, which knows more, ends the run and names why.
ROBOT_GRACE_S = OUTAGE_S + 5.0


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


def exit_text(code: int) -> str:
    """``killed by SIGKILL`` for a signal death (Popen's negative status), else the status."""
    if code >= 0:
        return f"exited with status {code}"
    try:
        return f"killed by {signal.Signals(-code).name}"
    except ValueError:
        return f"killed by signal {-code}"


@contextmanager
def interruptible(cm: AbstractContextManager) -> Iterator[object]:
    """``with interruptible(cm) as value``: as ``with cm as value``, but ``cm`` is entered in a
    helper thread while the main thread waits in Python, so that a Ctrl-C is raised at once
    even while the enter blocks in native code (``zenoh.open`` retrying a router that is not up
    yet runs no Python signal handler until it returns).  If the wait is interrupted, the
    helper exits ``cm`` itself once its enter returns."""
    result: dict[str, object] = {}
    done, lock = threading.Event(), threading.Lock()
    abandoned = False

    def enter() -> None:
        try:
            result["value"] = cm.__enter__()
        except BaseException as exc:  # handed to the waiting thread
            result["error"] = exc
        with lock:
            done.set()
            late = abandoned
        if late and "value" in result:
            with suppress(Exception):
                cm.__exit__(None, None, None)

    threading.Thread(target=enter, name="interruptible-enter", daemon=True).start()
    try:
        while not done.wait(0.05):
            pass
    except BaseException:
        with lock:
            abandoned = not done.is_set()
        if not abandoned and "value" in result:
            cm.__exit__(None, None, None)
        raise
    if "error" in result:
        raise result["error"]
    with ExitStack() as stack:
        stack.push(cm)
        yield result["value"]


def quiet_interrupts(hurry: Callable[[], None]) -> Callable[[], None]:
    """From now on (a run is shutting down) SIGINT / SIGTERM call ``hurry`` instead of raising:
    a second Ctrl-C speeds the shutdown up (``hurry`` may only send signals: it runs between
    two bytecodes of whatever the main thread is doing) but never cuts it, so the summary is
    still written.  Returns a function restoring the previous handlers (main thread only;
    elsewhere nothing changes)."""
    if threading.current_thread() is not threading.main_thread():
        return lambda: None
    old = {sig: signal.signal(sig, lambda _s, _f: hurry()) for sig in STOP_SIGNALS}

    def restore() -> None:
        for sig, previous in old.items():
            signal.signal(sig, previous)

    return restore
