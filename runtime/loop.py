"""The loop every robot process runs (agent and target shells share it).

One loop owns the process's state: it takes each delivered message from the transport and hands
it to ``handle``.  It returns why it stopped: ``"stop"`` (the supervisor's Stop),
``"supervisor-gone"`` (its liveliness token vanished after having been seen, so no orphan
outlives its supervisor), ``"orphaned"`` (the parent process that started it died) or
``"signal"`` (SIGTERM / SIGINT).
"""

from __future__ import annotations

from collections.abc import Callable

from covtrack.common.protocol import messages as m
from covtrack.common.types import SUPERVISOR
from covtrack.runtime.bus import Presence
from covtrack.runtime.lifetime import parent_gone, record_stop_signals
from covtrack.runtime.transport import Delivery, Transport


def serve(tr: Transport, handle: Callable[[Delivery], None], poll_s: float = 0.2,
          parent: int | None = None) -> str:
    """Hand every delivery to ``handle`` until a stop; return why (see the module docstring).

    ``parent``: the pid of the process that started this one, checked every ``poll_s``.  The
    signal handlers stay installed after the return: a late SIGTERM must not cut the process's
    shutdown (closing its session) short.
    """
    stop, _restore = record_stop_signals()
    seen_supervisor = False
    while not stop:
        if parent_gone(parent):
            return "orphaned"
        item = tr.get(timeout=poll_s)
        if item is None:
            continue
        if isinstance(item, Presence):
            if item.kind == SUPERVISOR[0]:
                seen_supervisor |= item.alive
                if not item.alive and seen_supervisor:
                    return "supervisor-gone"
        elif isinstance(item.msg, m.Stop):
            return "stop"
        else:
            handle(item)
    return "signal"
