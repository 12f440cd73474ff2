"""Key expressions of covtrack: the only module where a Zenoh key is written.

Every key lives under ``covtrack/<run_id>/`` so that two runs sharing one router never see each
other's traffic (a run id is a single key chunk without wildcards, so ``covtrack/a/**`` and
``covtrack/b/**`` are disjoint). Layout::

    covtrack/<run>/inbox/<kind>/<pid>/from/<src kind>/<src pid>
                                          every message      link-layer frames and acks to one
                                                             process (common.protocol.link),
                                                             tagged with their sender
    covtrack/<run>/wake/<token>           (never sent)       a Bus's private key for waking its
                                                             own loop, session-local only
    covtrack/<run>/alive/<kind>/<pid>     liveliness token   every process

Every protocol message (StepPrepare, TargetPos, StepStart, Rect, AgentPos, Ghs, Done, Stop)
travels inside a frame on one directed link, so that faults and reliability are per link: there
are no broadcast keys.  The key of a frame names both ends: the receiver subscribes to its whole
inbox (:func:`inbox_all`) and checks that the sender tag of the key (:func:`parse_link`) is the
sender the frame claims; the router's access control lets a process put only on keys tagged with
its own name (``runtime.access``, whose rules are built from :func:`acl_keys`).

A process is named by its kind and an integer id ``pid`` >= 0 (``common.types``). Pure
functions, no I/O (docs/architecture.md, "The link layer").
"""

import re

from covtrack.common.types import PROCESS_KINDS

ROOT = "covtrack"

_RUN_ID = re.compile(r"[A-Za-z0-9_-]+")
MAX_RUN_ID = 64
_PID = re.compile(r"0|[1-9][0-9]*")


def check_run_id(run: str) -> str:
    """Return ``run`` if it is a valid run id (``[A-Za-z0-9_-]``, 1 to MAX_RUN_ID characters:
    it names a folder, every key of the run and its users' rules), else raise ValueError."""
    if not isinstance(run, str) or _RUN_ID.fullmatch(run) is None:
        raise ValueError(f"invalid run id {_shown(run)}: expected one or more of [A-Za-z0-9_-]")
    if len(run) > MAX_RUN_ID:
        raise ValueError(f"invalid run id {_shown(run)}: {len(run)} characters, at most "
                         f"{MAX_RUN_ID}")
    return run


def _shown(run) -> str:
    text = repr(run)
    return text if len(text) <= 40 else text[:37] + "..."


def _kind(kind: str) -> str:
    if kind not in PROCESS_KINDS:
        raise ValueError(f"invalid process kind {kind!r}: expected one of {PROCESS_KINDS}")
    return kind


def _id(value: int, what: str) -> str:
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise ValueError(f"invalid {what} {value!r}: expected an int >= 0")
    return str(value)


def _key(run: str, *chunks: str) -> str:
    return "/".join((ROOT, check_run_id(run), *chunks))


def run_all(run: str) -> str:
    """Every key of one run (for recorders and debugging)."""
    return _key(run, "**")


def inbox(run: str, kind: str, pid: int) -> str:
    """Unicast inbox of one process (Rect, GHS messages, acks...): the prefix of its links."""
    return _key(run, "inbox", _kind(kind), _id(pid, "process id"))


def inbox_all(run: str, kind: str, pid: int) -> str:
    """Everything put under one process's inbox, whoever it claims to come from."""
    return inbox(run, kind, pid) + "/**"


def link(run: str, dst_kind: str, dst: int, src_kind: str, src: int) -> str:
    """The key of the frames from ``(src_kind, src)`` to ``(dst_kind, dst)``."""
    return "/".join((inbox(run, dst_kind, dst), "from", _kind(src_kind), _id(src, "process id")))


def parse_link(key: str) -> tuple[tuple[str, int], tuple[str, int]]:
    """``((dst kind, dst id), (src kind, src id))`` of a key made by :func:`link`; ValueError
    for any other key (an untagged inbox key among them)."""
    chunks = key.split("/") if isinstance(key, str) else []
    if (
        len(chunks) != 8
        or chunks[0] != ROOT
        or _RUN_ID.fullmatch(chunks[1]) is None
        or chunks[2] != "inbox"
        or chunks[5] != "from"
        or chunks[3] not in PROCESS_KINDS
        or chunks[6] not in PROCESS_KINDS
        or _PID.fullmatch(chunks[4]) is None
        or _PID.fullmatch(chunks[7]) is None
    ):
        raise ValueError(f"not a covtrack link key: {key!r}")
    return (chunks[3], int(chunks[4])), (chunks[6], int(chunks[7]))


def acl_keys(run: str | None, kind: str, pid: int) -> dict[str, str]:
    """Key expressions of the access-control rules of process ``(kind, pid)`` in run ``run``
    (None: in every run): what it may put (``send``: keys tagged with its own name), subscribe
    to and receive (``inbox``: its own inbox), its liveliness token (``alive``), and the keys
    every process of the run shares (``inboxes``: subscriber declarations; ``tokens``)."""
    scope = ROOT + "/" + ("*" if run is None else check_run_id(run))
    me = f"{_kind(kind)}/{_id(pid, 'process id')}"
    return {"send": f"{scope}/inbox/*/*/from/{me}", "inbox": f"{scope}/inbox/{me}/**",
            "alive": f"{scope}/alive/{me}", "inboxes": f"{scope}/inbox/**",
            "tokens": f"{scope}/alive/**"}


def wake(run: str, token: str) -> str:
    """A Bus's private key for waking its own loop (``token``: its session's id)."""
    if not isinstance(token, str) or not re.fullmatch(r"[A-Za-z0-9]+", token):
        raise ValueError(f"wake token: expected letters and digits, got {token!r}")
    return _key(run, "wake", token)


def alive(run: str, kind: str, pid: int) -> str:
    """Liveliness token of one process."""
    return _key(run, "alive", _kind(kind), _id(pid, "process id"))


def alive_all(run: str) -> str:
    """Every liveliness token of the run."""
    return _key(run, "alive", "*", "*")


def alive_of(run: str, kind: str) -> str:
    """The liveliness tokens of the run's processes of one kind."""
    return _key(run, "alive", kind, "*")


def parse_alive(key: str) -> tuple[str, int]:
    """``(kind, pid)`` of a key made by :func:`alive`; ValueError for any other key."""
    chunks = key.split("/") if isinstance(key, str) else []
    if (
        len(chunks) != 5
        or chunks[0] != ROOT
        or _RUN_ID.fullmatch(chunks[1]) is None
        or chunks[2] != "alive"
        or chunks[3] not in PROCESS_KINDS
        or _PID.fullmatch(chunks[4]) is None
    ):
        raise ValueError(f"not a covtrack liveliness key: {key!r}")
    return chunks[3], int(chunks[4])
