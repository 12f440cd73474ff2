"""The command line of the processes a run is made of: ``covtrack agent``, ``target``, ``router``.

``covtrack.entry`` sends these three verbs here before anything of ``covtrack.supervisor`` is
imported (``--help`` included), and the fork server (``runtime.forkserver``) runs :func:`main`
in every robot it forks: a robot process loads the runtime, its own package and ``common``,
nothing of the supervisor.  ``covtrack --help`` lists the three verbs too: ``supervisor.cli``
builds their parsers with :func:`add_parsers`, the same ones.

Credentials: ``--secret-file FILE`` (the process derives its own password), or
``--credentials-fd N`` (``covtrack run`` hands each child its credentials in an inherited
pipe); the router takes ``--secret-file FILE`` with ``--agents N --targets M`` (the users it
admits) and ``--run-id ID`` (the run they may talk in; every run if absent), or
``--credentials-fd N``; without either it admits anybody, with a warning line.

ROS 2 (``runtime.ros2.cli``, docs/ros2.md): ``agent --ros2-robot NAME`` drives a ROS 2 robot,
``target --ros2-pose TOPIC`` follows a ``PoseStamped``; Cyclone DDS is imported only then.

``COVTRACK_MODULES_DIR``: when set, the process writes ``sorted(sys.modules)`` as JSON to
``<dir>/<verb>-<pid>.json`` as :func:`main` returns (after the process's work, before it
exits): the probe with which ``tests/test_purity.py`` checks from inside a real robot what it
loaded.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import textwrap

from covtrack.common.defaults import CONNECT_TIMEOUT_MS, LEASE_MS, LOCAL_ENDPOINT
from covtrack.common.protocol.topics import check_run_id
from covtrack.common.scenario.schema import ScenarioError
from covtrack.common.types import Addr
from covtrack.runtime import access
from covtrack.runtime.access import Credentials, RunAccess
from covtrack.runtime.ros2 import cli as ros2_cli

VERBS = ("agent", "target", "router")
MODULES_DIR = "COVTRACK_MODULES_DIR"
SECRET_HELP = ("file holding the run's secret (>= 16 characters, mode 600): the passwords of "
               "every process are derived from it (docs/security.md)")
MAX_ROUTER_USERS = 10_000  # agents, and targets, a router started with a secret admits
FD_HELP = "read this process's credentials from inherited file descriptor N (covtrack run)"
# A robot that lost its supervisor mid-run exits 3, so that a restart policy ("on-failure",
# docker-compose.yml) brings it back to rejoin the run; every other end is 0.
ROBOT_EXIT = {"supervisor-gone": 3}


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Descriptions wrapped paragraph by paragraph, an indented block (examples) kept as written;
    ``(default: X)`` after a flag's help, unless the help already names its default or there is
    none (None, False, an empty list)."""

    def _fill_text(self, text, width, indent):
        paragraphs = text.split("\n\n")
        return "\n\n".join(
            p if any(line.startswith("  ") for line in p.splitlines()[1:])
            else textwrap.fill(" ".join(p.split()), width, initial_indent=indent,
                               subsequent_indent=indent)
            for p in paragraphs)

    def _get_help_string(self, action):
        text = action.help or ""
        if (not action.option_strings or "default" in text.lower()
                or action.default in (None, False, [], argparse.SUPPRESS)):
            return text
        return f"{text} (default: %(default)s)"


def zenoh_flags(p, *, lease_default: int | None = LEASE_MS) -> None:
    """The Zenoh flags; ``lease_default=None``: ``--lease-ms`` overrides the scenario's
    ``faults.lease_ms`` (the lease of every process of the run), as ``run`` and ``supervisor``
    use it."""
    p.add_argument("-e", "--connect", action="append", default=None, metavar="ENDPOINT",
                   help=f"Zenoh router endpoint, e.g. {LOCAL_ENDPOINT}")
    p.add_argument("--connect-timeout-ms", type=int, default=CONNECT_TIMEOUT_MS, metavar="MS",
                   help="keep retrying the router this long before giving up [ms] (> 0)")
    p.add_argument("--lease-ms", type=int, default=lease_default, metavar="MS",
                   help="Zenoh lease: a hung process is seen gone after about this long [ms]"
                        + ("" if lease_default is not None else
                           "; sets faults.lease_ms (every process of the run; default: the "
                           f"scenario's, {LEASE_MS} unless it says otherwise)"))
    p.add_argument("--zenoh-config", default=None, metavar="FILE",
                   help="JSON5 Zenoh config whose TLS / authentication sections are added")


def add_parsers(sub) -> None:
    """``agent``, ``target`` and ``router`` with every flag they take."""
    for kind, what in (("agent", "one ground robot"), ("target", "one aerial robot")):
        p = sub.add_parser(kind, help=f"run {what} process", formatter_class=HelpFormatter)
        p.add_argument("--run-id", required=True, metavar="ID", help="the run's id")
        p.add_argument("--id", type=int, required=True, metavar="N", help=f"{kind} id")
        p.add_argument("--scenario", required=True, metavar="PATH",
                       help="the run's scenario.toml")
        p.add_argument("--parent", type=int, default=None, metavar="PID",
                       help="exit when this pid is gone")
        if kind == "agent":
            p.add_argument("--start", default=None, metavar="X,Y",
                           help="start position [m] (default: the scenario's)")
            p.add_argument("--heading", type=float, default=0.0, metavar="RAD",
                           help="start heading [rad]")
        zenoh_flags(p)
        _credential_flags(p)
        ros2_cli.add_robot_flags(p, kind)
    p = sub.add_parser("router", help="run a Zenoh router (a Python session in router mode)",
                       formatter_class=HelpFormatter)
    p.add_argument("-l", "--listen", action="append", default=None, metavar="ENDPOINT",
                   help=f"endpoint to listen on (default {LOCAL_ENDPOINT})")
    p.add_argument("--parent", type=int, default=None, metavar="PID",
                   help="exit when this pid is gone")
    p.add_argument("--zenoh-config", default=None, metavar="FILE",
                   help="JSON5 Zenoh config whose TLS / authentication sections are added")
    _credential_flags(p)
    p.add_argument("--run-id", default=None, metavar="ID",
                   help="with --secret-file: the run its users may talk in (default: any)")
    p.add_argument("--agents", type=int, default=None, metavar="N",
                   help="with --secret-file: admit agent-0 ... agent-(N-1)")
    p.add_argument("--targets", type=int, default=None, metavar="M",
                   help="with --secret-file: admit target-0 ... target-(M-1)")


def _credential_flags(p) -> None:
    p.add_argument("--secret-file", default=None, metavar="FILE", help=SECRET_HELP)
    p.add_argument("--credentials-fd", type=int, default=None, metavar="N", help=FD_HELP)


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


def _client(args, kind: str):
    from covtrack.runtime.access import client_auth
    from covtrack.runtime.session import apply_zenoh_config_file, client_config

    cfg = apply_zenoh_config_file(client_config(args.connect or [LOCAL_ENDPOINT],
                                                timeout_ms=args.connect_timeout_ms,
                                                lease_ms=args.lease_ms), args.zenoh_config)
    return client_auth(cfg, process_credentials(args, (kind, args.id)))


def _point(text: str | None):
    if text is None:
        return None
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise ScenarioError(f"--start: expected X,Y, got {text!r}") from None
    return (x, y)


def cmd_agent(args) -> int:
    from covtrack.agent.main import AgentConfig, main

    ros2_cli.check_robot(args)
    why = main(AgentConfig(args.run_id, args.id, args.scenario, _point(args.start), args.heading,
                           args.parent, args.ros2_robot, args.ros2_range), _client(args, "agent"))
    return ROBOT_EXIT.get(why, 0)


def cmd_target(args) -> int:
    from covtrack.target.main import TargetConfig, main

    ros2_cli.check_robot(args)
    why = main(TargetConfig(args.run_id, args.id, args.scenario, args.parent, args.ros2_pose,
                            args.ros2_range), _client(args, "target"))
    return ROBOT_EXIT.get(why, 0)


def cmd_router(args) -> int:
    import logging

    from covtrack.runtime.router import run_router

    logging.basicConfig(level=logging.INFO, stream=sys.stderr, format="%(name)s: %(message)s")
    run_router(args.listen or [LOCAL_ENDPOINT], zenoh_config_file=args.zenoh_config,
               parent=args.parent, access=router_access(args))
    return 0


COMMANDS = {"agent": cmd_agent, "target": cmd_target, "router": cmd_router}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="covtrack", formatter_class=HelpFormatter)
    add_parsers(parser.add_subparsers(dest="command", required=True, metavar="SUBCOMMAND"))
    return parser


def main(argv: list[str] | None = None) -> int:
    """``covtrack agent|target|router ...``; the exit status (a one-line error: 2)."""
    try:
        args = build_parser().parse_args(argv)
        return _command(args)
    finally:
        _write_modules(argv)


def _command(args) -> int:
    try:
        return COMMANDS[args.command](args)
    except KeyboardInterrupt:
        print("covtrack: interrupted", file=sys.stderr)
        return 130
    except FileNotFoundError as exc:
        print(f"covtrack: error: {exc.filename}: no such file", file=sys.stderr)
        return 2
    except (ConnectionError, ValueError) as exc:  # ScenarioError is a ValueError
        print(f"covtrack: error: {exc}", file=sys.stderr)
        return 2


def _write_modules(argv: list[str] | None) -> None:
    """The ``COVTRACK_MODULES_DIR`` probe (module docstring)."""
    folder = os.environ.get(MODULES_DIR)
    if not folder:
        return
    words = sys.argv[1:] if argv is None else argv
    verb = (words or ["none"])[0]
    path = os.path.join(folder, f"{verb}-{os.getpid()}.json")
    with open(path, "w", encoding="utf-8") as f:
        json.dump(sorted(sys.modules), f)
