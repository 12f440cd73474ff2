"""Message schema of covtrack: the registry of message kinds, their encoding and validation.

The kinds themselves (one frozen, slotted dataclass each, validated when built) are defined in
``common.protocol.message_kinds`` (the step protocol) and ``common.protocol.link_kinds`` (frames
and acks) and re-exported here, with the size limits of
``common.protocol.fields``: import them all from this module.

Wire format (msgpack): ``[SCHEMA_VERSION, KIND, field_1, ..., field_n]`` with the fields in
declaration order, tuples as arrays, ``counters`` as a map and None as nil. ``decode`` accepts only
that envelope, the exact schema version, known kinds, the field types of each kind, finite floats,
bounded sizes and, when ``n_agents`` / ``n_targets`` are given, known ids; anything else raises
``DecodeError`` (a ValueError) and nothing else. See docs/architecture.md, "The link layer".
"""

from dataclasses import fields
from operator import attrgetter
from typing import Any

import msgpack

from covtrack.common.protocol.fields import (
    GHS_MAX_DEPTH,
    GHS_MAX_LEN,
    INT_MAX,
    INT_MIN,
    MAX_COUNTER_NAME_CHARS,
    MAX_COUNTERS,
    MAX_IDS,
    MAX_PAYLOAD_BYTES,
    MAX_POLYGON_VERTICES,
    MAX_REASON_CHARS,
    PROCESS_KINDS,
    GhsBody,
    Point,
    _int,
    _short,
)
from covtrack.common.protocol.link_kinds import Ack, Frame
from covtrack.common.protocol.message_kinds import (
    AgentPos,
    Done,
    Ghs,
    Info,
    Message,
    Rect,
    StepPrepare,
    StepStart,
    Stop,
    TargetPos,
    TargetRange,
)

__all__ = [
    # the message kinds (common.protocol.message_kinds, .link_kinds)
    "Ack", "AgentPos", "Done", "Frame", "Ghs", "Info", "Message", "Rect", "StepPrepare",
    "StepStart", "Stop", "TargetPos", "TargetRange",
    # field types and limits (common.protocol.fields)
    "GHS_MAX_DEPTH", "GHS_MAX_LEN", "INT_MAX", "INT_MIN", "MAX_COUNTER_NAME_CHARS",
    "MAX_COUNTERS", "MAX_IDS", "MAX_PAYLOAD_BYTES", "MAX_POLYGON_VERTICES", "MAX_REASON_CHARS",
    "PROCESS_KINDS", "GhsBody", "Point",
    # registry and encoding (this module)
    "MESSAGE_TYPES", "PROTOCOL_TYPES", "SCHEMA_VERSION", "DecodeError", "decode", "encode",
]

SCHEMA_VERSION = 6  # 2: StepStart.in_range (the radio medium's links); 3: TargetRange, Info,
# Done.rect / known_targets / heard_targets (the network information model); 4:
# Done.beacons_missing / beacons_stale (best-effort delivery); 5: StepStart.pose (a process
# that rejoined is told where it stands); 6: the GHS Connect, Report and ChangeRoot in a Ghs
# body carry a node count (the early halt, docs/ghs.md)


class DecodeError(ValueError):
    """The bytes are not a valid covtrack message; ``str(exc)`` says why."""


MESSAGE_TYPES: tuple[type, ...] = (
    StepPrepare,
    TargetPos,
    StepStart,
    Rect,
    AgentPos,
    Ghs,
    Done,
    Stop,
    TargetRange,
    Info,
    Frame,
    Ack,
)
# what protocols exchange, carried inside link-layer frames (``common.protocol.link``)
PROTOCOL_TYPES: tuple[type, ...] = tuple(t for t in MESSAGE_TYPES if t not in (Frame, Ack))
_FIELDS = {cls: tuple(f.name for f in fields(cls)) for cls in MESSAGE_TYPES}
_BY_KIND = {cls.KIND: cls for cls in MESSAGE_TYPES}
# every kind has two fields or more, so each getter returns a tuple of the values in order
assert all(len(names) >= 2 for names in _FIELDS.values()), "a kind of one field: see encode"
_VALUES = {cls: attrgetter(*names) for cls, names in _FIELDS.items()}
# (agent id fields, target id fields) of each kind, checked against n_agents / n_targets
_ID_FIELDS = {cls: (getattr(cls, "AGENT_IDS", ()), getattr(cls, "TARGET_IDS", ()))
              for cls in MESSAGE_TYPES}


def encode(msg: Message) -> bytes:
    """msgpack bytes of ``msg`` (already valid: it was validated when it was built)."""
    values = _VALUES.get(type(msg))
    if values is None:
        raise TypeError(f"not a covtrack message: {type(msg).__name__}")
    return msgpack.packb([SCHEMA_VERSION, msg.KIND, *values(msg)])


def _no_ext(code: int, data: bytes) -> None:
    raise ValueError(f"msgpack extension type {code} is not allowed")


def _unpack(data: Any) -> Any:
    if not isinstance(data, bytes | bytearray | memoryview):
        raise DecodeError(f"expected bytes, got {type(data).__name__}")
    if len(data) > MAX_PAYLOAD_BYTES:
        raise DecodeError(f"payload of {len(data)} bytes > {MAX_PAYLOAD_BYTES}")
    try:
        return msgpack.unpackb(data, raw=False, strict_map_key=True, ext_hook=_no_ext)
    except Exception as exc:  # msgpack's own advice: its errors are not one class
        raise DecodeError(f"invalid msgpack: {type(exc).__name__}: {_short(str(exc))}") from None


def _envelope(obj: Any) -> tuple[type, list]:
    if type(obj) is not list or len(obj) < 2:
        raise DecodeError("expected a msgpack array [version, kind, fields...]")
    version, kind, values = obj[0], obj[1], obj[2:]
    if type(version) is not int or version != SCHEMA_VERSION:
        raise DecodeError(f"schema version {_short(version)}, expected {SCHEMA_VERSION}")
    cls = _BY_KIND.get(kind) if type(kind) is str else None
    if cls is None:
        raise DecodeError(f"unknown message kind {_short(kind)}")
    n_fields = len(_FIELDS[cls])
    if len(values) != n_fields:
        raise DecodeError(f"{kind}: expected {n_fields} fields, got {len(values)}")
    return cls, values


def _check_ids(msg: Message, limit: int | None, names: tuple[str, ...], what: str) -> None:
    if limit is None:
        return
    for name in names:
        value = getattr(msg, name)
        if value is None:  # an optional list of ids (Done.known_targets)
            continue
        ids = value if isinstance(value, tuple) else (value,)
        if ids and max(ids) >= limit:
            raise DecodeError(f"{msg.KIND}.{name}: unknown {what} id {max(ids)} (n={limit})")


def decode(data: bytes, *, n_agents: int | None = None, n_targets: int | None = None) -> Message:
    """The message in ``data``; DecodeError (and nothing else) if ``data`` is not a valid one.

    With ``n_agents`` / ``n_targets`` given, agent ids must be < n_agents and target ids
    < n_targets.
    """
    if n_agents is not None and (type(n_agents) is not int or not 0 <= n_agents <= INT_MAX):
        _int(n_agents, "n_agents")
    if n_targets is not None and (type(n_targets) is not int or not 0 <= n_targets <= INT_MAX):
        _int(n_targets, "n_targets")
    cls, values = _envelope(_unpack(data))
    try:
        msg = cls(*values)
    except (TypeError, ValueError, OverflowError) as exc:
        raise DecodeError(f"{cls.KIND}: {exc}") from None
    agent_ids, target_ids = _ID_FIELDS[cls]
    if agent_ids:
        _check_ids(msg, n_agents, agent_ids, "agent")
    if target_ids:
        _check_ids(msg, n_targets, target_ids, "target")
    if cls is Frame or cls is Ack:
        _check_link_ends(msg, n_agents, n_targets)
    return msg


def _check_link_ends(msg: Frame | Ack, n_agents: int | None, n_targets: int | None) -> None:
    """A frame's or ack's ends must be known processes (one supervisor, id 0)."""
    for end, kind, pid in (("src", msg.src_kind, msg.src), ("dst", msg.dst_kind, msg.dst)):
        limit = n_agents if kind == "agent" else n_targets if kind == "target" else \
            None if n_agents is None else 1
        if limit is not None and pid >= limit:
            raise DecodeError(f"{msg.KIND}.{end}: unknown id {pid}")
