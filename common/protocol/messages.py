"""Message schema of covtrack: every message on the wire, with its encoding and validation.

One frozen, slotted dataclass per message kind (``KIND`` is its tag). Constructing a message
validates and normalises its fields (numpy scalars and arrays become Python ints, floats and
tuples), so an invalid message cannot be built and ``encode`` cannot emit bytes a peer rejects.

Wire format (msgpack): ``[SCHEMA_VERSION, KIND, field_1, ..., field_n]`` with the fields in
declaration order, tuples as arrays, ``counters`` as a map and None as nil. ``decode`` accepts only
that envelope, the exact schema version, known kinds, the field types below, finite floats,
bounded sizes and, when ``n_agents`` / ``n_targets`` are given, known ids; anything else raises
``DecodeError`` (a ValueError) and nothing else. See docs/architecture.md, "The link layer".
"""

from dataclasses import dataclass, field, fields
from typing import Any, ClassVar

import msgpack

from covtrack.common.protocol.fields import (  # noqa: F401 - the limits are part of this module's interface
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
    _body,
    _bool,
    _counters,
    _float,
    _ids,
    _int,
    _kind,
    _payload,
    _point,
    _points,
    _seq,
    _set,
    _short,
    _text,
)

SCHEMA_VERSION = 1


class DecodeError(ValueError):
    """The bytes are not a valid covtrack message; ``str(exc)`` says why."""


@dataclass(frozen=True, slots=True)
class StepPrepare:
    """Supervisor -> each target: publish your position for step ``step``.

    ``live``: the live agents, which receive TargetPos too (importance functions).
    """

    KIND: ClassVar[str] = "StepPrepare"
    AGENT_IDS: ClassVar[tuple[str, ...]] = ("live",)
    step: int
    live: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        _set(self, "step", _int(self.step, "step"))
        _set(self, "live", _ids(self.live, "live"))


@dataclass(frozen=True, slots=True)
class TargetPos:
    """Target -> all: position of target ``target_id`` at step ``step``."""

    KIND: ClassVar[str] = "TargetPos"
    TARGET_IDS: ClassVar[tuple[str, ...]] = ("target_id",)
    step: int
    target_id: int
    pos: Point

    def __post_init__(self) -> None:
        _set(self, "step", _int(self.step, "step"))
        _set(self, "target_id", _int(self.target_id, "target_id"))
        _set(self, "pos", _point(self.pos, "pos"))


@dataclass(frozen=True, slots=True)
class StepStart:
    """Supervisor -> all agents: step ``step`` begins; ``boundary`` is a subset of ``live``."""

    KIND: ClassVar[str] = "StepStart"
    AGENT_IDS: ClassVar[tuple[str, ...]] = ("boundary", "live")
    TARGET_IDS: ClassVar[tuple[str, ...]] = ("targets",)
    step: int
    boundary: tuple[int, ...]
    live: tuple[int, ...]
    targets: tuple[int, ...] = ()  # live targets, whose TargetPos the agents wait for

    def __post_init__(self) -> None:
        _set(self, "step", _int(self.step, "step"))
        _set(self, "boundary", _ids(self.boundary, "boundary"))
        _set(self, "live", _ids(self.live, "live"))
        _set(self, "targets", _ids(self.targets, "targets"))
        if not set(self.boundary) <= set(self.live):
            raise ValueError("boundary: agents that are not live")


@dataclass(frozen=True, slots=True)
class Rect:
    """Supervisor -> one boundary agent: Q(k) as ``(xmin, xmax, ymin, ymax)``."""

    KIND: ClassVar[str] = "Rect"
    step: int
    rect: tuple[float, float, float, float]

    def __post_init__(self) -> None:
        _set(self, "step", _int(self.step, "step"))
        seq = _seq(self.rect, "rect", 4)
        if len(seq) != 4:
            raise ValueError(f"rect: expected 4 numbers, got {len(seq)}")
        xmin, xmax, ymin, ymax = (_float(v, "rect") for v in seq)
        if xmin > xmax or ymin > ymax:
            raise ValueError("rect: expected xmin <= xmax and ymin <= ymax")
        _set(self, "rect", (xmin, xmax, ymin, ymax))


@dataclass(frozen=True, slots=True)
class AgentPos:
    """Agent -> all: beacon with p_i(k)."""

    KIND: ClassVar[str] = "AgentPos"
    AGENT_IDS: ClassVar[tuple[str, ...]] = ("agent_id",)
    step: int
    agent_id: int
    pos: Point

    def __post_init__(self) -> None:
        _set(self, "step", _int(self.step, "step"))
        _set(self, "agent_id", _int(self.agent_id, "agent_id"))
        _set(self, "pos", _point(self.pos, "pos"))


@dataclass(frozen=True, slots=True)
class Ghs:
    """Agent -> agent: envelope of one GHS message; ``common.protocol.ghs`` decodes ``body``."""

    KIND: ClassVar[str] = "Ghs"
    AGENT_IDS: ClassVar[tuple[str, ...]] = ("src", "dst")
    step: int
    src: int
    dst: int
    body: GhsBody

    def __post_init__(self) -> None:
        _set(self, "step", _int(self.step, "step"))
        _set(self, "src", _int(self.src, "src"))
        _set(self, "dst", _int(self.dst, "dst"))
        _set(self, "body", _body(self.body, "body"))


@dataclass(frozen=True, slots=True)
class Done:
    """Agent -> supervisor: end of step k for agent ``agent_id``.

    ``pos`` is p_i(k), ``goal`` p_i(k+1), ``cell`` the polygon of W_i, ``voronoi`` and ``mst``
    the Voronoi and tree neighbours. ``counters`` is a plain dict kept out of the hash: do not
    mutate it.
    """

    KIND: ClassVar[str] = "Done"
    AGENT_IDS: ClassVar[tuple[str, ...]] = ("agent_id", "voronoi", "mst")
    step: int
    agent_id: int
    pos: Point
    goal: Point
    centroid: Point
    cell: tuple[Point, ...]
    voronoi: tuple[int, ...]
    mst: tuple[int, ...]
    boundary: bool
    counters: dict[str, int] = field(hash=False)
    heading: float | None = None
    command: Point | None = None  # unicycle: the commanded goal (goal = position reached)

    def __post_init__(self) -> None:
        _set(self, "step", _int(self.step, "step"))
        _set(self, "agent_id", _int(self.agent_id, "agent_id"))
        for name in ("pos", "goal", "centroid"):
            _set(self, name, _point(getattr(self, name), name))
        _set(self, "cell", _points(self.cell, "cell"))
        _set(self, "voronoi", _ids(self.voronoi, "voronoi"))
        _set(self, "mst", _ids(self.mst, "mst"))
        _set(self, "boundary", _bool(self.boundary, "boundary"))
        _set(self, "counters", _counters(self.counters, "counters"))
        if self.heading is not None:
            _set(self, "heading", _float(self.heading, "heading"))
        if self.command is not None:
            _set(self, "command", _point(self.command, "command"))


@dataclass(frozen=True, slots=True)
class Stop:
    """Supervisor -> all: the run ends after step ``step``."""

    KIND: ClassVar[str] = "Stop"
    step: int
    reason: str

    def __post_init__(self) -> None:
        _set(self, "step", _int(self.step, "step"))
        _set(self, "reason", _text(self.reason, "reason", MAX_REASON_CHARS))


@dataclass(frozen=True, slots=True)
class Frame:
    """Link layer (``common.protocol.link``): one message on the directed link src -> dst of a
    round.

    ``payload`` is the ``encode``d message; it is decoded (and validated) on delivery.
    """

    KIND: ClassVar[str] = "Frame"
    round: int
    src_kind: str
    src: int
    dst_kind: str
    dst: int
    seq: int
    payload: bytes

    def __post_init__(self) -> None:
        _link_fields(self)
        _set(self, "seq", _int(self.seq, "seq"))
        _set(self, "payload", _payload(self.payload, "payload"))


@dataclass(frozen=True, slots=True)
class Ack:
    """Link layer: every seq <= ``cum`` of the stream (round, dst -> src) arrived, and ``sack``."""

    KIND: ClassVar[str] = "Ack"
    round: int
    src_kind: str
    src: int
    dst_kind: str
    dst: int
    cum: int
    sack: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        _link_fields(self)
        _set(self, "cum", _int(self.cum, "cum", lo=-1))
        _set(self, "sack", _ids(self.sack, "sack"))


def _link_fields(msg: Any) -> None:
    _set(msg, "round", _int(msg.round, "round"))
    for end in ("src", "dst"):
        _set(msg, f"{end}_kind", _kind(getattr(msg, f"{end}_kind"), f"{end}_kind"))
        _set(msg, end, _int(getattr(msg, end), end))


Message = (StepPrepare | TargetPos | StepStart | Rect | AgentPos | Ghs | Done | Stop | Frame
           | Ack)
MESSAGE_TYPES: tuple[type, ...] = (
    StepPrepare,
    TargetPos,
    StepStart,
    Rect,
    AgentPos,
    Ghs,
    Done,
    Stop,
    Frame,
    Ack,
)
# what protocols exchange, carried inside link-layer frames (``common.protocol.link``)
PROTOCOL_TYPES: tuple[type, ...] = tuple(t for t in MESSAGE_TYPES if t not in (Frame, Ack))
_FIELDS = {cls: tuple(f.name for f in fields(cls)) for cls in MESSAGE_TYPES}
_BY_KIND = {cls.KIND: cls for cls in MESSAGE_TYPES}


def encode(msg: Message) -> bytes:
    """msgpack bytes of ``msg`` (already valid: it was validated when it was built)."""
    names = _FIELDS.get(type(msg))
    if names is None:
        raise TypeError(f"not a covtrack message: {type(msg).__name__}")
    return msgpack.packb([SCHEMA_VERSION, msg.KIND, *[getattr(msg, n) for n in names]])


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
        ids = value if isinstance(value, tuple) else (value,)
        if ids and max(ids) >= limit:
            raise DecodeError(f"{msg.KIND}.{name}: unknown {what} id {max(ids)} (n={limit})")


def decode(data: bytes, *, n_agents: int | None = None, n_targets: int | None = None) -> Message:
    """The message in ``data``; DecodeError (and nothing else) if ``data`` is not a valid one.

    With ``n_agents`` / ``n_targets`` given, agent ids must be < n_agents and target ids
    < n_targets.
    """
    if n_agents is not None:
        _int(n_agents, "n_agents")
    if n_targets is not None:
        _int(n_targets, "n_targets")
    cls, values = _envelope(_unpack(data))
    try:
        msg = cls(*values)
    except (TypeError, ValueError, OverflowError) as exc:
        raise DecodeError(f"{cls.KIND}: {exc}") from None
    _check_ids(msg, n_agents, getattr(cls, "AGENT_IDS", ()), "agent")
    _check_ids(msg, n_targets, getattr(cls, "TARGET_IDS", ()), "target")
    if isinstance(msg, Frame | Ack):
        limits = {"agent": n_agents, "target": n_targets,
                  "supervisor": None if n_agents is None else 1}
        for end in ("src", "dst"):
            limit = limits[getattr(msg, f"{end}_kind")]
            if limit is not None and getattr(msg, end) >= limit:
                raise DecodeError(f"{msg.KIND}.{end}: unknown id {getattr(msg, end)}")
    return msg
