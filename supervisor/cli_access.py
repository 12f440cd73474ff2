"""The access flags of the ``covtrack`` subcommands (closed runs, ``runtime.access``), and what
they turn into: a process's credentials, a router's users and rules.

- ``run``: ``--open`` (admit anybody: debugging with outside tools), ``--secret-file FILE``
  (derive the passwords from a secret, e.g. to join a router started with it);
- ``supervisor``, ``agent``, ``target``: ``--secret-file FILE`` (the process derives its own
  password); ``agent``, ``target``: ``--credentials-fd N`` (``covtrack run`` hands each child its
  credentials in an inherited pipe);
- ``router``: ``--secret-file FILE`` with ``--agents N --targets M`` (the users it admits) and
  ``--run-id ID`` (the run they may talk in; every run if absent), or ``--credentials-fd N``.
  Without either it admits anybody, with a warning line.
"""

from __future__ import annotations

from covtrack.common.protocol.topics import check_run_id
from covtrack.common.types import Addr
from covtrack.runtime import access
from covtrack.runtime.access import Credentials, RunAccess

SECRET_HELP = ("file holding the run's secret (>= 16 characters, mode 600): the passwords of "
               "every process are derived from it (docs/security.md)")
MAX_ROUTER_USERS = 10_000  # agents, and targets, a router started with a secret admits
FD_HELP = "read this process's credentials from inherited file descriptor N (covtrack run)"


def add_flags(sub) -> None:
    """Add the access flags to the parsers of ``sub`` (built by ``supervisor.cli``)."""
    parsers = sub.choices
    parsers["run"].add_argument(
        "--open", action="store_true",
        help="no credentials: the run's router admits anybody (debugging; prints a warning)")
    for name in ("run", "supervisor", "agent", "target", "router"):
        parsers[name].add_argument("--secret-file", default=None, metavar="FILE",
                                   help=SECRET_HELP)
    for name in ("agent", "target", "router"):
        parsers[name].add_argument("--credentials-fd", type=int, default=None, metavar="N",
                                   help=FD_HELP)
    p = parsers["router"]
    p.add_argument("--run-id", default=None, metavar="ID",
                   help="with --secret-file: the run its users may talk in (default: any)")
    p.add_argument("--agents", type=int, default=None, metavar="N",
                   help="with --secret-file: admit agent-0 ... agent-(N-1)")
    p.add_argument("--targets", type=int, default=None, metavar="M",
                   help="with --secret-file: admit target-0 ... target-(M-1)")


def process_credentials(args, who: Addr) -> Credentials | None:
    """The credentials process ``who`` presents (None: none); ValueError (one line) if bad.
    The keys of its frames (``runtime.seal``) are noted for its transport
    (``access.use_frame_keys``); with neither flag, a warning says its frames go unsigned."""
    cred = _credentials(args, who)
    access.use_frame_keys(who, None if cred is None else cred.keys)
    return cred


def _credentials(args, who: Addr) -> Credentials | None:
    if args.secret_file is not None and getattr(args, "credentials_fd", None) is not None:
        raise ValueError("--secret-file and --credentials-fd: give one")
    if getattr(args, "credentials_fd", None) is not None:
        try:
            cred = Credentials.from_json(access.receive(args.credentials_fd))
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"--credentials-fd {args.credentials_fd}: {exc}") from None
        if cred.user != access.user(who):
            raise ValueError(f"--credentials-fd {args.credentials_fd}: credentials of "
                             f"{cred.user}, not of {access.user(who)}")
        return cred
    if args.secret_file is not None:
        secret = access.read_secret(args.secret_file)
        return Credentials(access.user(who), access.derive_password(secret, who),
                           access.frame_keys_apart(secret, args.run_id, who))
    access.frame_keys_apart(None, getattr(args, "run_id", ""), who)  # the warning line
    return None


def router_access(args) -> RunAccess | None:
    """The users and rules of ``covtrack router`` (None: open, with a warning line)."""
    if args.credentials_fd is not None:
        if args.secret_file is not None:
            raise ValueError("--secret-file and --credentials-fd: give one")
        try:
            return RunAccess.from_json(access.receive(args.credentials_fd))
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"--credentials-fd {args.credentials_fd}: {exc}") from None
    if args.secret_file is None:
        if args.agents is not None or args.targets is not None or args.run_id is not None:
            raise ValueError("--run-id, --agents, --targets: need --secret-file")
        access.warn("router started without --secret-file: it admits anybody who reaches it")
        return None
    for flag, n in (("--agents", args.agents), ("--targets", args.targets)):
        if n is None or not 0 <= n <= MAX_ROUTER_USERS:
            raise ValueError(f"{flag}: with --secret-file, give the number of processes "
                             f"(0 to {MAX_ROUTER_USERS}), got {n}")
    if args.run_id is not None:
        check_run_id(args.run_id)
    secret = access.read_secret(args.secret_file)
    return RunAccess.derive(secret, args.run_id, access.processes(args.agents, args.targets))
