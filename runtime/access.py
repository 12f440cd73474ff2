"""Who may join a run: per-process credentials and the router's access control.

A closed run (the default of ``covtrack run``) gives every process its own Zenoh user/password
(``transport/auth/usrpwd``): the user of process ``(kind, id)`` is ``kind-id`` (``agent-3``,
``target-0``, ``supervisor-0``).  The router accepts only those users, and its access control
(Zenoh's ``access_control``, default deny) lets each of them

- put only on keys tagged with its own name (``covtrack/<run>/inbox/*/*/from/agent/3``),
- subscribe to and receive only its own inbox (``covtrack/<run>/inbox/agent/3/**``),
- declare only its own liveliness token, and see every token and subscriber of the run.

So a frame's key names its real sender, and the receiver checks that it is the one the frame
claims (``runtime.transport``).  The passwords are either random, one set per run
(:meth:`RunAccess.generate`), or derived from a secret the user provides (:meth:`RunAccess.derive`:
HMAC-SHA256 of the secret and the user name), which docker compose and several hosts use.

Hand-over without a command line or a world-readable file: :func:`handover` writes a process's
credentials into a pipe whose read end the child inherits (``--credentials-fd N``), and
:func:`receive` reads them once.  The router's dictionary of users reaches Zenoh the same way:
``dictionary_file`` names ``/proc/self/fd/N`` of a pipe (Zenoh reads it once, at open), so it
never touches a file system.  docs/security.md has the threat model.
"""

from __future__ import annotations

import fcntl
import hashlib
import hmac
import json
import os
import secrets
import stat
import sys
from dataclasses import dataclass, field
from pathlib import Path

import zenoh

from covtrack.common.protocol import topics
from covtrack.common.types import PROCESS_KINDS, SUPERVISOR, Addr
from covtrack.runtime import seal
from covtrack.runtime.seal import LinkKeys

MIN_SECRET_CHARS = 16
PIPE_LIMIT = 65_536  # bytes a pipe holds by default (Linux)


def user(who: Addr) -> str:
    """The Zenoh user name of process ``who``: ``agent-3``."""
    kind, pid = who
    if kind not in PROCESS_KINDS or isinstance(pid, bool) or not isinstance(pid, int) or pid < 0:
        raise ValueError(f"not a covtrack process: {who!r}")
    return f"{kind}-{pid}"


def parse_user(name: str) -> Addr:
    kind, _, pid = name.partition("-")
    if kind not in PROCESS_KINDS or not pid.isdigit() or str(int(pid)) != pid:
        raise ValueError(f"not a covtrack user name (kind-id, e.g. agent-3): {name!r}")
    return kind, int(pid)


def processes(n_agents: int, n_targets: int) -> list[Addr]:
    """Every process of a run of ``n_agents`` agents and ``n_targets`` targets."""
    return [SUPERVISOR, *(("agent", i) for i in range(n_agents)),
            *(("target", t) for t in range(n_targets))]


@dataclass(frozen=True)
class RunAccess:
    """The users of one run and their passwords; ``run_id`` None: rules for every run id."""

    run_id: str | None
    passwords: dict[str, str] = field(repr=False)

    @classmethod
    def generate(cls, run_id: str, who: list[Addr]) -> RunAccess:
        """Random passwords (128 bits each), made for one run and forgotten with it."""
        return cls(run_id, {user(w): secrets.token_hex(16) for w in who})

    @classmethod
    def derive(cls, secret: bytes, run_id: str | None, who: list[Addr]) -> RunAccess:
        """The passwords every host computes alike from ``secret`` (``read_secret``)."""
        return cls(run_id, {user(w): derive_password(secret, w) for w in who})

    def dictionary(self) -> str:
        """Zenoh's ``dictionary_file`` format: one ``user:password`` per line."""
        return "".join(f"{u}:{p}\n" for u, p in sorted(self.passwords.items()))

    def acl(self) -> dict:
        """The router's ``access_control`` section: default deny, then what each user may."""
        rules, subjects, policies = [], [], []
        for name in sorted(self.passwords):
            keys = topics.acl_keys(self.run_id, *parse_user(name))
            own = [_rule(f"{name}/send", "ingress", ["put"], keys["send"]),
                   _rule(f"{name}/receive", "egress", ["put"], keys["inbox"]),
                   _rule(f"{name}/subscribe", "ingress", ["declare_subscriber"], keys["inbox"]),
                   _rule(f"{name}/token", "ingress", ["liveliness_token"], keys["alive"])]
            rules += own
            subjects.append({"id": name, "usernames": [name]})
            policies.append({"rules": [r["id"] for r in own], "subjects": [name]})
        keys = topics.acl_keys(self.run_id, *SUPERVISOR)
        shared = [_rule("run/subscribers", "egress", ["declare_subscriber"], keys["inboxes"]),
                  _rule("run/tokens", "egress", ["liveliness_token"], keys["tokens"]),
                  _rule("run/watch", "ingress",
                        ["declare_liveliness_subscriber", "liveliness_query"], keys["tokens"])]
        rules += shared
        subjects.append({"id": "run", "usernames": sorted(self.passwords)})
        policies.append({"rules": [r["id"] for r in shared], "subjects": ["run"]})
        return {"enabled": True, "default_permission": "deny", "rules": rules,
                "subjects": subjects, "policies": policies}

    def credentials(self, who: Addr) -> Credentials:
        name = user(who)
        return Credentials(name, self.passwords[name])

    def to_json(self) -> str:
        return json.dumps({"run_id": self.run_id, "passwords": self.passwords})

    @classmethod
    def from_json(cls, text: str) -> RunAccess:
        data = json.loads(text)
        for name in data["passwords"]:
            parse_user(name)
        return cls(data["run_id"], dict(data["passwords"]))


def _rule(rid: str, flow: str, messages: list[str], key: str) -> dict:
    return {"id": rid, "permission": "allow", "flows": [flow], "messages": messages,
            "key_exprs": [key]}


@dataclass(frozen=True)
class Credentials:
    """One process's user and password (None: it presents none, an open run), and the keys of
    its links (``runtime.seal``: None, its frames are not authenticated)."""

    user: str
    password: str | None = field(default=None, repr=False)
    keys: LinkKeys | None = field(default=None, repr=False, compare=False)

    def to_json(self) -> str:
        data: dict = {"user": self.user}
        if self.password is not None:
            data["password"] = self.password
        if self.keys is not None:
            data["keys"] = {peer: key.hex() for peer, key in self.keys.table().items()}
        return json.dumps(data)

    @classmethod
    def from_json(cls, text: str) -> Credentials:
        data = json.loads(text)
        me = parse_user(data["user"])
        password = data.get("password")
        if password is not None and not isinstance(password, str):
            raise ValueError("password: expected a string")
        keys = None
        if "keys" in data:
            table = {}
            for peer, key in dict(data["keys"]).items():
                parse_user(peer)
                table[peer] = bytes.fromhex(key)
            keys = LinkKeys(me, "", table=table)
        return cls(data["user"], password, keys)


def derive_password(secret: bytes, who: Addr) -> str:
    return hmac.new(secret, f"covtrack/{user(who)}".encode(), hashlib.sha256).hexdigest()[:32]


def read_secret(path: str | Path, flag: str = "--secret-file") -> bytes:
    """The secret in ``path`` (surrounding whitespace stripped); ValueError (one line) if the
    file is missing, readable by other users, or holds fewer than MIN_SECRET_CHARS."""
    try:
        with open(path, "rb") as f:
            mode = os.fstat(f.fileno()).st_mode
            data = f.read(4096).strip()
    except OSError as exc:
        raise ValueError(f"{flag}: {path}: {exc.strerror}") from None
    if mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise ValueError(f"{flag}: {path}: readable by other users (mode "
                         f"{stat.S_IMODE(mode):04o}); chmod 600 {path}")
    if len(data) < MIN_SECRET_CHARS:
        raise ValueError(f"{flag}: {path}: the secret must hold at least {MIN_SECRET_CHARS} "
                         f"characters, found {len(data)}")
    return data


def client_auth(config: zenoh.Config, cred: Credentials | None) -> zenoh.Config:
    """Present ``cred`` (None, or no password: nothing) when ``config``'s session opens."""
    if cred is not None and cred.password is not None:
        config.insert_json5("transport/auth/usrpwd/user", json.dumps(cred.user))
        config.insert_json5("transport/auth/usrpwd/password", json.dumps(cred.password))
    return config


def router_auth(config: zenoh.Config, access: RunAccess) -> tuple[zenoh.Config, int]:
    """Admit only ``access``'s users, with its rules; returns the config and the fd of the
    dictionary's pipe, to close once the session is open (Zenoh reads it at open)."""
    fd = pipe_with(access.dictionary())
    config.insert_json5("transport/auth/usrpwd/dictionary_file",
                        json.dumps(f"/proc/self/fd/{fd}"))
    config.insert_json5("access_control", json.dumps(access.acl()))
    return config, fd


def pipe_with(text: str) -> int:
    """The read end of a pipe holding ``text``, written whole and closed before anybody reads
    (a pipe holds 64 KiB; a larger text grows it, up to the system's ``pipe-max-size``, 1 MiB
    by default).  The parent closes it once the child that inherits it has started."""
    data = text.encode()
    read, write = os.pipe()
    try:
        if len(data) > PIPE_LIMIT:
            try:
                fcntl.fcntl(write, fcntl.F_SETPIPE_SZ, len(data))
            except OSError:
                raise ValueError(f"credentials of {len(data)} bytes do not fit a pipe") from None
        os.write(write, data)
    except BaseException:
        os.close(read)
        raise
    finally:
        os.close(write)
    return read


handover = pipe_with


def warn(text: str) -> None:
    print(f"covtrack: warning: {text}", file=sys.stderr)


@dataclass(frozen=True)
class Admission:
    """How a run admits its processes: ``mode`` (``summary.json``'s ``access``) is
    ``closed`` (``access``: the users and rules), ``open`` or ``zenoh-config`` (the user/password
    of ``--zenoh-config``).  ``frames``: the run's link keys (``runtime.seal``; None: frames are
    not authenticated), whatever the mode."""

    mode: str
    access: RunAccess | None = None
    frames: LinkKeys | None = field(default=None, repr=False)

    def credentials(self, who: Addr) -> Credentials | None:
        """What process ``who`` gets: its password (if closed) and the keys of its links."""
        password = None if self.access is None else self.access.credentials(who).password
        if self.frames is None:
            return None if password is None else Credentials(user(who), password)
        keys = LinkKeys(who, self.frames.run_id,
                        table=self.frames.table_for(who, self.frames.peers))
        return Credentials(user(who), password, keys)


def admission(run_id: str, n_agents: int, n_targets: int, *, local_router: bool,
              open_run: bool = False, secret_file: str | None = None,
              zenoh_config_file: str | None = None) -> Admission:
    """Decide how a run is closed; ValueError (one line) for contradicting or bad inputs.

    ``open_run``: nobody authenticates (a warning line).  A ``zenoh_config_file`` with a
    ``usrpwd`` section: its credentials are used as they are (no per-run rules).  Else the run's
    processes get passwords derived from ``secret_file``, or random ones when this run starts
    its own router; connecting to another router without a secret is open (that router's
    own rules decide).  In every mode the frames are authenticated (``runtime.seal``): with
    keys derived from ``secret_file``, or from a master made for this run.
    """
    user_auth = zenoh_config_file is not None and sets_user_password(zenoh_config_file)
    if open_run and (secret_file is not None or user_auth):
        raise ValueError("--open: contradicts " + ("--secret-file" if secret_file else
                                                   "the usrpwd section of --zenoh-config"))
    if secret_file is not None and user_auth:
        raise ValueError(f"--secret-file: contradicts the usrpwd section of {zenoh_config_file}")
    who = processes(n_agents, n_targets)
    secret = None if secret_file is None else read_secret(secret_file)
    master = seal.new_master() if secret is None else seal.master_from_secret(secret)
    frames = LinkKeys(SUPERVISOR, run_id, master=master, peers=who)
    if open_run:
        warn("--open: this run's router admits anybody who reaches it, without credentials "
             "(for debugging with outside tools; they can read, not write)")
        return Admission("open", frames=frames)
    if user_auth:
        return Admission("zenoh-config", frames=frames)
    if secret is not None:
        return Admission("closed", RunAccess.derive(secret, run_id, who), frames)
    if local_router:
        return Admission("closed", RunAccess.generate(run_id, who), frames)
    return Admission("open", frames=frames)  # another's router: its own rules decide who joins


def frame_keys_apart(secret: bytes | None, run_id: str, who: Addr) -> LinkKeys | None:
    """The link keys of process ``who`` started apart (``covtrack supervisor``, ``agent``,
    ``target``): derived from the run's ``secret``, or None with a warning line (no secret:
    its frames go unauthenticated, docs/security.md)."""
    if secret is None:
        warn(f"{user(who)} started without --secret-file: its frames carry no MAC and it "
             "takes frames from anybody who reaches the router, in any process's name")
        return None
    return LinkKeys(who, run_id, master=seal.master_from_secret(secret))


_PROCESS_KEYS: dict[Addr, LinkKeys | None] = {}


def use_frame_keys(who: Addr, keys: LinkKeys | None) -> None:
    """Note the link keys of this process, ``who`` (its command line read them), for
    ``runtime.transport.open_transport``."""
    _PROCESS_KEYS[who] = keys


def frame_keys(who: Addr) -> LinkKeys | None:
    """The link keys noted for ``who`` in this process (None: unauthenticated frames)."""
    return _PROCESS_KEYS.get(who)


def sets_user_password(path: str | Path) -> bool:
    """Whether the Zenoh config file ``path`` has a ``transport/auth/usrpwd`` section."""
    key = "transport/auth/usrpwd"
    try:
        return zenoh.Config.from_file(str(path)).get_json(key) != zenoh.Config().get_json(key)
    except zenoh.ZError as exc:
        raise ValueError(f"{path}: not a readable Zenoh config file: {exc}") from None


def receive(fd: int, flag: str = "--credentials-fd") -> str:
    """Read the credentials a parent left in the inherited ``fd``, and close it."""
    try:
        with os.fdopen(fd, "rb") as f:
            return f.read().decode()
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"{flag} {fd}: cannot read credentials: {exc}") from None
