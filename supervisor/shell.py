"""The loop every robot process runs (agent and target shells share it).

One loop owns the process's state: it takes each queued item from the bus and hands messages to
``handle``.  It returns why it stopped: ``"stop"`` (the supervisor's Stop), ``"supervisor-gone"``
(its liveliness token vanished after having been seen — no orphan outlives its supervisor) or
``"signal"`` (SIGTERM / SIGINT).
"""

from __future__ import annotations

import signal
from collections.abc import Callable

from common import messages as m
from supervisor.bus import Bus, Presence


def _signal_flag() -> list[int]:
    flag: list[int] = []
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda s, _f: flag.append(s))
    return flag


def serve(bus: Bus, handle: Callable[[m.Message], None], poll_s: float = 0.5) -> str:
    stop = _signal_flag()
    seen_supervisor = False
    while not stop:
        item = bus.get(timeout=poll_s)
        if item is None:
            continue
        msg = item[1]
        if isinstance(msg, Presence):
            if msg.kind == "supervisor":
                seen_supervisor |= msg.alive
                if not msg.alive and seen_supervisor:
                    return "supervisor-gone"
        elif isinstance(msg, m.Stop):
            return "stop"
        else:
            handle(msg)
    return "signal"
