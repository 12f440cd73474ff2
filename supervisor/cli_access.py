"""The access flags of ``covtrack run`` and ``supervisor`` (closed runs, ``runtime.access``),
and what they turn into: a process's credentials.

- ``run``: ``--open`` (admit anybody: debugging with outside tools), ``--secret-file FILE``
  (derive the passwords from a secret, e.g. to join a router started with it);
- ``supervisor``: ``--secret-file FILE`` (the process derives its own password).

The access flags of ``agent``, ``target`` and ``router``, and what they turn into, are in
``runtime.process_cli``.
"""

from __future__ import annotations

from covtrack.runtime.process_cli import (  # noqa: F401 - the robot verbs' own, used here too
    FD_HELP,
    MAX_ROUTER_USERS,
    SECRET_HELP,
    process_credentials,
    router_access,
)


def add_flags(sub) -> None:
    """Add the access flags of ``run`` and ``supervisor`` to the parsers of ``sub`` (built by
    ``supervisor.cli``; ``agent``, ``target`` and ``router`` have theirs from
    ``runtime.process_cli``)."""
    parsers = sub.choices
    parsers["run"].add_argument(
        "--open", action="store_true",
        help="no credentials: the run's router admits anybody (debugging; prints a warning)")
    for name in ("run", "supervisor"):
        parsers[name].add_argument("--secret-file", default=None, metavar="FILE",
                                   help=SECRET_HELP)
