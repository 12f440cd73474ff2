"""The run's processes under signals (``supervisor.run.launch``): a child is spawned whole or
not at all, a second Ctrl-C kills every child at once, and the slow imports come before the run
directory is made with interrupts held back (docs/faults.md, "Interrupts")."""

from __future__ import annotations

import contextlib
import os
import signal
from collections.abc import Iterator
from contextlib import contextmanager

from covtrack.runtime.lifetime import quiet_interrupts
from covtrack.supervisor.run.fleet import Fleet


def preload(rerun: str | None) -> None:
    """The Recorder's imports (seconds of matplotlib on a loaded machine), made before the
    Recorder is, so that a Ctrl-C meanwhile is not held back with its run directory."""
    from covtrack.supervisor.output.extras import import_sink, plots_wanted

    if plots_wanted():
        with contextlib.suppress(ImportError):
            import covtrack.supervisor.output.plots  # noqa: F401
    if rerun != "off":
        with contextlib.suppress(ImportError):
            import_sink()


@contextmanager
def interrupts_noted() -> Iterator[list[int]]:
    """While the block runs, SIGINT / SIGTERM are only noted in the list it yields (the caller
    acts on them after).  Handlers are swapped, the signal mask is not: a child started in the
    block would inherit a blocked mask across exec, and then ignore SIGTERM."""
    noted: list[int] = []
    restore = quiet_interrupts(lambda: noted.append(1))
    try:
        yield noted
    finally:
        restore()


def spawn(fleet: Fleet, name: str, argv: list[str], credentials: str | None) -> None:
    """``fleet.spawn``, whole: a Ctrl-C landing in it is raised once the child is in the fleet
    (else a child started but not recorded would never be stopped)."""
    with interrupts_noted() as noted:
        fleet.spawn(name, argv, credentials)
    if noted:
        raise KeyboardInterrupt


def kill_all(fleet: Fleet) -> None:
    """SIGKILL every child not reaped yet (signals only: it runs inside a signal handler)."""
    for c in [*fleet.children.values(), *fleet.retired]:
        if c.proc.returncode is None:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(c.proc.pid, signal.SIGKILL)
