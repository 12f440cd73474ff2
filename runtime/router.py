"""Zenoh router as a plain Python session (no zenohd binary needed).

Every covtrack process is a Zenoh client of this router (see ``runtime.bus``). Run it with
``covtrack router --listen tcp/127.0.0.1:7447``; it logs one line on stderr once it
listens and stops on SIGTERM / SIGINT (or, in-process, when ``stop_event`` is set).
"""

import argparse
import logging
import signal
import socket
import sys
import threading
from collections.abc import Callable

from covtrack.common.defaults import LOCAL_ENDPOINT
from covtrack.runtime.bus import open_session, router_config

DEFAULT_LISTEN = LOCAL_ENDPOINT
_POLL_S = 0.05  # how often the blocked router checks for a stop request

log = logging.getLogger("covtrack.router")


def free_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago (for tests)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def _on_signals(flag: list[int]) -> Callable[[], None]:
    """Record SIGTERM / SIGINT in ``flag``; return a function restoring the old handlers.

    The handler only appends to a list: setting a threading.Event from a signal handler can
    deadlock with the main thread's own wait on it.
    """
    if threading.current_thread() is not threading.main_thread():
        return lambda: None

    def handler(signum: int, _frame: object) -> None:
        flag.append(signum)

    old = {sig: signal.signal(sig, handler) for sig in (signal.SIGTERM, signal.SIGINT)}

    def restore() -> None:
        for sig, previous in old.items():
            signal.signal(sig, previous)

    return restore


def run_router(listen: list[str], stop_event: threading.Event | None = None,
               zenoh_config_file: str | None = None) -> None:
    """Route on ``listen`` until ``stop_event`` is set or SIGTERM / SIGINT arrives.

    Signals are handled only when called from the main thread. Raises ConnectionError if the
    endpoints cannot be listened on (e.g. the port is taken). ``zenoh_config_file``: TLS and
    authentication sections to add (``supervisor.deploy.compose.apply_zenoh_config_file``).
    """
    stop = stop_event if stop_event is not None else threading.Event()
    signalled: list[int] = []
    restore = _on_signals(signalled)
    try:
        config = router_config(listen)
        if zenoh_config_file is not None:
            from covtrack.supervisor.deploy.compose import apply_zenoh_config_file

            apply_zenoh_config_file(config, zenoh_config_file)
        with open_session(config) as session:
            log.info("router %s listening on %s", session.zid(), " ".join(listen))
            while not signalled and not stop.wait(_POLL_S):
                pass
            log.info("router stopping (%s)", "signal" if signalled else "stop event")
    finally:
        restore()


def main(argv: list[str] | None = None) -> int:
    """``python -m covtrack.runtime.router [-l ENDPOINT]...``; returns the exit status."""
    parser = argparse.ArgumentParser(
        prog="python -m runtime.router",
        description="Zenoh router for covtrack runs (a Python session in router mode).",
    )
    parser.add_argument(
        "-l",
        "--listen",
        action="append",
        metavar="ENDPOINT",
        help=f"endpoint to listen on, repeatable (default {DEFAULT_LISTEN})",
    )
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, stream=sys.stderr, format="%(name)s: %(message)s")
    try:
        run_router(args.listen or [DEFAULT_LISTEN])
    except ConnectionError as exc:
        log.error("%s", exc)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
