"""The loop every robot process runs (agent and target shells share it).

One loop owns the process's state: it takes each delivered message from the transport and hands
it to ``handle``.  It returns why it stopped: ``"stop"`` (the supervisor's Stop),
``"supervisor-gone"`` (its liveliness token vanished after having been seen, so no orphan
outlives its supervisor), ``"orphaned"`` (the parent process that started it died) or
``"signal"`` (SIGTERM / SIGINT).
"""

from __future__ import annotations

import os
import signal
from collections.abc import Callable

from covtrack.common.protocol import messages as m
from covtrack.runtime.bus import Presence
from covtrack.runtime.transport import Delivery, Transport


def _signal_flag() -> list[int]:
    flag: list[int] = []
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda s, _f: flag.append(s))
    return flag


def serve(tr: Transport, handle: Callable[[Delivery], None], poll_s: float = 0.2,
          parent: int | None = None) -> str:
    stop = _signal_flag()
    seen_supervisor = False
    while not stop:
        if parent is not None and os.getppid() != parent:
            return "orphaned"
        item = tr.get(timeout=poll_s)
        if item is None:
            continue
        if isinstance(item, Presence):
            if item.kind == "supervisor":
                seen_supervisor |= item.alive
                if not item.alive and seen_supervisor:
                    return "supervisor-gone"
        elif isinstance(item.msg, m.Stop):
            return "stop"
        else:
            handle(item)
    return "signal"
