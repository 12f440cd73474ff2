"""Zenoh router as a plain Python session (no zenohd binary needed).

Every covtrack process is a Zenoh client of this router (``runtime.session``).  Run it with
``covtrack router -l ENDPOINT`` (``supervisor.cli``); it logs one line once it listens and one
when it stops, on SIGTERM / SIGINT, when its parent process is gone, or (in-process) when
``stop_event`` is set.  Given a ``runtime.access.RunAccess``, it admits only that run's users
and enforces their access-control rules; without one it admits anybody who reaches it.
"""

import logging
import os
import socket
import threading

from covtrack.runtime.access import RunAccess, router_auth
from covtrack.runtime.lifetime import parent_gone, record_stop_signals
from covtrack.runtime.session import apply_zenoh_config_file, open_session, router_config

_POLL_S = 0.05  # how often the blocked router checks for a stop request

log = logging.getLogger("covtrack.router")


def free_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago (for tests and local runs)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def run_router(listen: list[str], stop_event: threading.Event | None = None,
               zenoh_config_file: str | None = None, parent: int | None = None,
               access: RunAccess | None = None) -> None:
    """Route on ``listen`` until ``stop_event`` is set, SIGTERM / SIGINT arrives or the
    process ``parent`` (a pid; None: not watched) is no longer this one's parent.

    Signals are handled only when called from the main thread. Raises ConnectionError if the
    endpoints cannot be listened on (e.g. the port is taken). ``zenoh_config_file``: TLS and
    authentication sections to add (``runtime.session.apply_zenoh_config_file``); ``access``:
    the only users admitted, and their rules (``runtime.access``).
    """
    stop = stop_event if stop_event is not None else threading.Event()
    signalled, restore = record_stop_signals()
    try:
        config = apply_zenoh_config_file(router_config(listen), zenoh_config_file)
        fd = None
        if access is not None:
            config, fd = router_auth(config, access)
        try:
            session = open_session(config)
        finally:
            if fd is not None:
                os.close(fd)  # read at open: the dictionary is gone from this process's fds
        with session:
            closed = "open to anybody" if access is None else \
                f"closed: {len(access.passwords)} users, run {access.run_id or 'any'}"
            log.info("router %s listening on %s (%s)", session.zid(), " ".join(listen), closed)
            while not (signalled or parent_gone(parent) or stop.wait(_POLL_S)):
                pass
            why = "signal" if signalled else "stop event" if stop.is_set() else "parent gone"
            log.info("router stopping (%s)", why)
    finally:
        restore()
