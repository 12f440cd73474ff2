"""The loop every robot process runs (agent and target shells share it).

One loop owns the process's state: it takes each delivered message from the transport and hands
it to ``handle``.  It returns why it stopped: ``"stop"`` (the supervisor's Stop),
``"supervisor-gone"`` (its liveliness token vanished after having been seen and did not come
back within ``ROBOT_GRACE_S``, so no orphan outlives its supervisor, and a paused supervisor or
router is waited for), ``"orphaned"`` (the parent process that started it died) or
``"signal"`` (SIGTERM / SIGINT).
"""

from __future__ import annotations

import time
from collections.abc import Callable

from covtrack.common.protocol import messages as m
from covtrack.common.protocol.link import ATTEMPTS_PER_STEP
from covtrack.common.types import SUPERVISOR
from covtrack.runtime.bus import Presence
from covtrack.runtime.lifetime import ROBOT_GRACE_S, parent_gone, record_stop_signals
from covtrack.runtime.transport import Delivery, Transport


def serve(tr: Transport, handle: Callable[[Delivery], None], poll_s: float = 0.2,
          parent: int | None = None, grace_s: float = ROBOT_GRACE_S) -> str:
    """Hand every delivery to ``handle`` until a stop; return why (see the module docstring).

    ``parent``: the pid of the process that started this one, checked every ``poll_s``.  The
    signal handlers stay installed after the return: a late SIGTERM must not cut the process's
    shutdown (closing its session) short.
    """
    stop, _restore = record_stop_signals()
    seen_supervisor = False
    rematched = -1  # the last redone round whose start made every key's match be asked again
    gone_at: float | None = None  # when the supervisor's token vanished (None: it is there)
    while not stop:
        if parent_gone(parent):
            return "orphaned"
        if gone_at is not None and time.monotonic() - gone_at >= grace_s:
            return "supervisor-gone"
        item = tr.get(timeout=poll_s)
        if item is None:
            continue
        if isinstance(item, Presence):
            if item.kind == SUPERVISOR[0]:
                seen_supervisor |= item.alive
                gone_at = None if item.alive or not seen_supervisor else \
                    gone_at or time.monotonic()
        elif isinstance(item.msg, m.Stop):
            return "stop"
        else:
            if item.round % ATTEMPTS_PER_STEP and item.round > rematched and \
                    item.src == SUPERVISOR:
                tr.bus.rematch()  # a step redone: a process was lost, maybe replaced
                rematched = item.round
            handle(item)
    return "signal"
