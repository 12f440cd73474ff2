"""``covtrack compose SCENARIO``: write the docker-compose file of a scenario.

One service per process of a distributed run (docs/deployment.md, "Docker compose"): a Zenoh
router (the robot image running ``covtrack router``, so router and clients share the pinned
Zenoh 1.10.2), the supervisor, and one service per agent and per target with explicit ids, so
N agents need no hand editing.  Router, agents and targets run ``covtrack-robot`` (the base
install), the supervisor ``covtrack-supervisor`` (``covtrack[supervisor]``): the two targets of
the Dockerfile, built by ``make images``.  The robots have the restart policy ``on-failure``:
a robot killed, or cut off until it lost the supervisor, comes back and rejoins the run (the
supervisor waits ``$COVTRACK_PROCESS_TIMEOUT`` s for it, ``supervisor.run.rejoin``).  Every
client connects to ``tcp/router:7447`` (or ``$COVTRACK_ROUTER``, a router on another host) and
keeps retrying for ``CONNECT_TIMEOUT_MS``,
so start order does not matter; the router has a healthcheck the clients wait for, and its port
is published on the host as ``$COVTRACK_PORT`` (default 7447).  The robots and the supervisor
are on two Docker networks (``robots``, ``control``) joined only through the router.  The
scenario file is mounted read-only, ``./runs`` is bind-mounted for the run directory, and the
run id comes from ``$COVTRACK_RUN_ID`` (default ``--run-id``).

The run is closed (docs/security.md): a compose secret, the file ``$COVTRACK_SECRET_FILE``
(default ``./secrets/covtrack.key``, made by the user, mode 600), is mounted into every service
at ``/run/secrets/covtrack_secret``; each process derives its own password from it
(``--secret-file``), and the router admits exactly the run's users, each on its own keys.  Every
service runs as ``$COVTRACK_UID:$COVTRACK_GID`` (default 1000:1000), the owner of that file.

The YAML is written by :func:`dumps`, a small emitter for this fixed structure (nested mappings
whose leaves are JSON scalars or JSON arrays, both valid YAML), and read back by :func:`loads`,
which accepts exactly that subset.  No YAML library is needed.  (Zenoh config files for
``--zenoh-config`` are read by ``runtime.session``.)
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
from pathlib import Path

from covtrack.common.defaults import CONNECT_TIMEOUT_MS
from covtrack.common.defaults import ZENOH_PORT as PORT
from covtrack.common.protocol.topics import check_run_id
from covtrack.common.scenario.schema import load

ROBOT_IMAGE = "covtrack-robot"  # Dockerfile target robot: router, agents, targets
SUPERVISOR_IMAGE = "covtrack-supervisor"  # Dockerfile target supervisor
RUN_ID = "compose"
CONNECT = f"tcp/${{COVTRACK_ROUTER:-router}}:{PORT}"  # another host: COVTRACK_ROUTER=10.0.0.5
LISTEN = f"tcp/0.0.0.0:{PORT}"
PUBLISH = f"${{COVTRACK_PORT:-{PORT}}}:{PORT}"  # the router's port on the host
SCENARIO_DIR = "/covtrack/scenarios"  # where the scenario is mounted, read-only
RUNS_DIR = "/covtrack/runs"  # where ./runs is mounted
COMPOSE_VERSION = "3.8"  # accepted by Debian's docker-compose 1.29 and by compose v2
# Two networks joined only through the router, as robots and supervisor on different hosts:
# the router is on both, the robots only on ROBOTS_NET, the supervisor only on CONTROL_NET.
ROBOTS_NET, CONTROL_NET = "robots", "control"
SECRET = "covtrack_secret"  # the compose secret: the file the user made, mounted in every service
SECRET_FILE = "${COVTRACK_SECRET_FILE:-./secrets/covtrack.key}"
SECRET_INSIDE = f"/run/secrets/{SECRET}"
USER = "${COVTRACK_UID:-1000}:${COVTRACK_GID:-1000}"  # the secret file's owner
# A robot killed, or cut off until it lost the supervisor (exit 3), is restarted and rejoins;
# one that ends normally (exit 0 on Stop) is not. The supervisor waits PROCESS_TIMEOUT for it.
ROBOT_RESTART = "on-failure"
PROCESS_TIMEOUT = "${COVTRACK_PROCESS_TIMEOUT:-60}"
HEALTHCHECK = ("import socket; "
               f"socket.create_connection(('127.0.0.1', {PORT}), 1).close()")


# -- the compose document ---------------------------------------------------------------------
def _source(path: Path, base: Path) -> str:
    rel = Path(os.path.relpath(path.resolve(), base.resolve())).as_posix()
    return rel if rel.startswith("../") else f"./{rel}"


def _client(command: list[str], image: str, volumes: list[str], depends: dict,
            network: str, restart: str = "no") -> dict:
    return {"image": image, "command": [*command, "--secret-file", SECRET_INSIDE], "init": True,
            "restart": restart, "user": USER, "volumes": volumes, "secrets": [SECRET],
            "depends_on": depends, "networks": [network]}


def _router(image: str, run: str, n_agents: int, n_targets: int) -> dict:
    command = ["router", "-l", LISTEN, "--secret-file", SECRET_INSIDE, "--run-id", run,
               "--agents", str(n_agents), "--targets", str(n_targets)]
    return {
        "image": image, "command": command, "init": True, "user": USER, "secrets": [SECRET],
        "ports": [PUBLISH],
        "healthcheck": {"test": ["CMD", "python", "-c", HEALTHCHECK], "interval": "2s",
                        "timeout": "2s", "retries": 30},
        "networks": [ROBOTS_NET, CONTROL_NET],
    }


def build(scenario: str | Path, *, base: str | Path = ".", robot_image: str = ROBOT_IMAGE,
          supervisor_image: str = SUPERVISOR_IMAGE, run_id: str = RUN_ID) -> dict:
    """The compose document (a dict) of the scenario file ``scenario``.

    ``base`` is the folder the compose file will live in: host paths are relative to it.
    ``robot_image`` runs the router, the agents and the targets; ``supervisor_image`` the
    supervisor.
    Raises ScenarioError if the scenario is invalid, ValueError for a bad run id.
    """
    scenario = Path(scenario)
    sc = load(scenario)
    check_run_id(run_id)
    run = f"${{COVTRACK_RUN_ID:-{run_id}}}"
    inside = f"{SCENARIO_DIR}/{scenario.name}"
    mount = f"{_source(scenario, Path(base))}:{inside}:ro"
    wait_router = {"router": {"condition": "service_healthy"}}
    services: dict[str, dict] = {"router": _router(robot_image, run, sc.n_agents, sc.n_targets)}
    robots = [("agent", i) for i in range(sc.n_agents)]
    robots += [("target", t) for t in range(sc.n_targets)]
    sup = ["supervisor", inside, "--run-id", run, "--out", RUNS_DIR, "-e", CONNECT,
           "--connect-timeout-ms", str(CONNECT_TIMEOUT_MS), "--no-progress",
           "--process-timeout", PROCESS_TIMEOUT]
    depends = {**wait_router, **{f"{k}-{i}": {"condition": "service_started"}
                                 for k, i in robots}}
    services["supervisor"] = _client(sup, supervisor_image, [mount, f"./runs:{RUNS_DIR}"],
                                     depends, CONTROL_NET)
    for kind, i in robots:
        argv = [kind, "--run-id", run, "--id", str(i), "--scenario", inside, "-e", CONNECT,
                "--connect-timeout-ms", str(CONNECT_TIMEOUT_MS)]
        services[f"{kind}-{i}"] = _client(argv, robot_image, [mount], wait_router, ROBOTS_NET,
                                          ROBOT_RESTART)
    return {"version": COMPOSE_VERSION, "services": services,
            "networks": {ROBOTS_NET: {}, CONTROL_NET: {}},
            "secrets": {SECRET: {"file": SECRET_FILE}}}


def header(scenario: str | Path, out: str) -> str:
    return (f"# Generated by `covtrack compose {Path(scenario).as_posix()} -o {out}`: do not "
            "edit, regenerate.\n"
            "# Usage (docs/deployment.md): make images && mkdir -p runs && a secret in "
            "./secrets/covtrack.key (mode 600) && "
            "COVTRACK_RUN_ID=run1 docker-compose run --rm supervisor; docker-compose down\n")


# -- a YAML writer and reader for this structure ----------------------------------------------
_PLAIN_KEY = re.compile(r"[A-Za-z_][A-Za-z0-9_.-]*\Z")


def _leaf(value) -> str:
    if isinstance(value, list) and all(isinstance(v, str | int) for v in value):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, bool | int | str):
        return json.dumps(value, ensure_ascii=False)  # strings always quoted: "no", "7447:7447"
    raise TypeError(f"cannot write {value!r}: expected str, int, bool or a list of them")


def _emit(node: dict, depth: int, lines: list[str]) -> None:
    for key, value in node.items():
        name = key if _PLAIN_KEY.match(key) else json.dumps(key)
        pad = "  " * depth
        if isinstance(value, dict) and value:
            lines.append(f"{pad}{name}:")
            _emit(value, depth + 1, lines)
        else:
            lines.append(f"{pad}{name}: {'{}' if value == {} else _leaf(value)}")


def dumps(doc: dict, comment: str = "") -> str:
    """YAML for nested dicts whose leaves are str, int, bool or lists of str / int."""
    lines: list[str] = []
    _emit(doc, 0, lines)
    return comment + "\n".join(lines) + "\n"


def _key(body: str, where: str) -> tuple[str, str]:
    if body.startswith('"'):
        key, end = json.JSONDecoder().raw_decode(body)
        rest = body[end:]
    else:
        key, sep, rest = body.partition(":")
        rest = sep + rest
    if not rest.startswith(":") or not key:
        raise ValueError(f"{where}: expected 'key: value' or 'key:'")
    return key, rest[1:].strip()


def loads(text: str) -> dict:
    """Read what :func:`dumps` writes (full-line comments allowed); ValueError otherwise."""
    root: dict = {}
    stack: list[tuple[int, dict]] = [(-1, root)]
    for n, line in enumerate(text.splitlines(), 1):
        body = line.strip()
        if not body or body.startswith("#"):
            continue
        where = f"line {n}"
        indent = len(line) - len(line.lstrip(" "))
        while stack[-1][0] >= indent:
            stack.pop()
        key, rest = _key(body, where)
        parent = stack[-1][1]
        if rest:
            try:
                parent[key] = {} if rest == "{}" else json.loads(rest)
            except json.JSONDecodeError as exc:
                raise ValueError(f"{where}: {key}: not a JSON value: {rest!r} ({exc})") from None
        else:
            parent[key] = {}
            stack.append((indent, parent[key]))
    return root


# -- the command ------------------------------------------------------------------------------
def add_parser(subparsers) -> argparse.ArgumentParser:
    """Add ``compose`` to the ``covtrack`` subcommands."""
    p = subparsers.add_parser("compose", help="write the docker-compose file of a scenario")
    p.add_argument("scenario", help="scenario TOML file, e.g. scenarios/base.toml")
    p.add_argument("-o", "--output", default="docker-compose.yml", metavar="PATH",
                   help="file to write, '-' for stdout (default docker-compose.yml)")
    p.add_argument("--run-id", default=RUN_ID, metavar="ID",
                   help=f"run id when $COVTRACK_RUN_ID is unset (default {RUN_ID})")
    p.add_argument("--robot-image", default=ROBOT_IMAGE, metavar="IMAGE",
                   help=f"image of the router, agents and targets (default {ROBOT_IMAGE})")
    p.add_argument("--supervisor-image", default=SUPERVISOR_IMAGE, metavar="IMAGE",
                   help=f"image of the supervisor (default {SUPERVISOR_IMAGE})")
    p.add_argument("--check", action="store_true",
                   help="write nothing; exit 1 if the output file differs from the generated")
    return p


def render(args) -> str:
    base = Path(".") if args.output == "-" else Path(args.output).parent
    doc = build(args.scenario, base=base, robot_image=args.robot_image,
                supervisor_image=args.supervisor_image, run_id=args.run_id)
    return dumps(doc, header(args.scenario, args.output))


def cmd_compose(args) -> int:
    """Write (or ``--check``) the compose file; 0 on success, 1 if out of date, 2 on errors."""
    try:
        text = render(args)
    except ValueError as exc:  # ScenarioError is one
        print(f"covtrack: error: {exc}", file=sys.stderr)
        return 2
    if args.check:
        try:
            current = Path(args.output).read_text(encoding="utf-8")
        except OSError:
            current = None
        if current != text:
            print(f"covtrack: error: {args.output} is out of date: run covtrack compose "
                  f"{args.scenario} -o {args.output}", file=sys.stderr)
            return 1
        print(f"{args.output} is up to date")
        return 0
    if args.output == "-":
        sys.stdout.write(text)
        return 0
    try:
        Path(args.output).write_text(text, encoding="utf-8")
    except OSError as exc:
        print(f"covtrack: error: cannot write {args.output}: {exc.strerror or exc}",
              file=sys.stderr)
        return 2
    print(f"wrote {args.output}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m covtrack.supervisor.deploy.compose SCENARIO [-o FILE]``: ``covtrack compose``."""
    parser = argparse.ArgumentParser(prog="covtrack")
    add_parser(parser.add_subparsers(dest="command", required=True))
    argv = sys.argv[1:] if argv is None else argv
    return cmd_compose(parser.parse_args(["compose", *argv]))


if __name__ == "__main__":
    sys.exit(main())
