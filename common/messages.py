"""Message schema of covtrack: every message on the wire, with its encoding and validation.

One frozen, slotted dataclass per message kind (``KIND`` is its tag). Constructing a message
validates and normalises its fields (numpy scalars and arrays become Python ints, floats and
tuples), so an invalid message cannot be built and ``encode`` cannot emit bytes a peer rejects.

Wire format (msgpack): ``[SCHEMA_VERSION, KIND, field_1, ..., field_n]`` with the fields in
declaration order, tuples as arrays, ``counters`` as a map and None as nil. ``decode`` accepts only
that envelope, the exact schema version, known kinds, the field types below, finite floats,
bounded sizes and, when ``n_agents`` / ``n_targets`` are given, known ids; anything else raises
``DecodeError`` (a ValueError) and nothing else. See ARCHITECTURE.md, "Processes and Zenoh".
"""

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any, ClassVar

import msgpack

SCHEMA_VERSION = 1
MAX_PAYLOAD_BYTES = 4 * 1024 * 1024  # above the largest valid message (~2 MB)
MAX_POLYGON_VERTICES = 4096
MAX_IDS = 100_000
MAX_REASON_CHARS = 200
MAX_COUNTERS = 256
MAX_COUNTER_NAME_CHARS = 64
GHS_MAX_DEPTH = 3
GHS_MAX_LEN = 16
INT_MIN, INT_MAX = -(2**63), 2**63 - 1

Point = tuple[float, float]
GhsBody = tuple[Any, ...]  # ints, floats, None and such tuples, <= GHS_MAX_DEPTH deep


class DecodeError(ValueError):
    """The bytes are not a valid covtrack message; ``str(exc)`` says why."""


_set = object.__setattr__


def _short(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _scalar(value: Any) -> Any:
    """Unwrap a 0-d numpy value (np.int64, np.float32, np.bool_) into a Python scalar."""
    if getattr(value, "ndim", None) == 0 and hasattr(value, "item"):
        return value.item()
    return value


# Each converter has a fast path for the plain types msgpack produces; the slow path accepts
# what Python code may pass (numpy scalars and arrays, IntEnum) or raises TypeError/ValueError.


def _int(value: Any, name: str, lo: int = 0, hi: int = INT_MAX) -> int:
    if type(value) is not int:
        value = _scalar(value)
        if not isinstance(value, int) or isinstance(value, bool):
            raise TypeError(f"{name}: expected an int, got {type(value).__name__}")
        value = int(value)
    if not lo <= value <= hi:
        raise ValueError(f"{name}: {value} outside [{lo}, {hi}]")
    return value


def _float(value: Any, name: str) -> float:
    if type(value) is not float:
        value = _scalar(value)
        if type(value) is int:
            if not INT_MIN <= value <= INT_MAX:
                raise ValueError(f"{name}: {_short(value)} is too large")
        elif not isinstance(value, float):
            raise TypeError(f"{name}: expected a float, got {type(value).__name__}")
        value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name}: {value} is not finite")
    return value


def _bool(value: Any, name: str) -> bool:
    value = _scalar(value)
    if type(value) is not bool:
        raise TypeError(f"{name}: expected a bool, got {type(value).__name__}")
    return value


def _text(value: Any, name: str, max_chars: int) -> str:
    if not isinstance(value, str):
        raise TypeError(f"{name}: expected a str, got {type(value).__name__}")
    if len(value) > max_chars:
        raise ValueError(f"{name}: {len(value)} characters > {max_chars}")
    return str(value)


def _seq(value: Any, name: str, max_len: int) -> list | tuple:
    if not isinstance(value, (list, tuple)):
        if not hasattr(value, "tolist"):
            raise TypeError(f"{name}: expected a sequence, got {type(value).__name__}")
        value = value.tolist()  # numpy array
        if not isinstance(value, list):
            raise TypeError(f"{name}: expected a sequence, got a 0-d array")
    if len(value) > max_len:
        raise ValueError(f"{name}: {len(value)} items > {max_len}")
    return value


def _point(value: Any, name: str) -> Point:
    seq = _seq(value, name, 2)
    if len(seq) != 2:
        raise ValueError(f"{name}: expected 2 coordinates, got {len(seq)}")
    return (_float(seq[0], name), _float(seq[1], name))


def _points(value: Any, name: str) -> tuple[Point, ...]:
    seq = _seq(value, name, MAX_POLYGON_VERTICES)
    return tuple(_point(p, f"{name}[{i}]") for i, p in enumerate(seq))


def _ids(value: Any, name: str) -> tuple[int, ...]:
    seq = _seq(value, name, MAX_IDS)
    if all(type(i) is int for i in seq) and (not seq or 0 <= min(seq) <= max(seq) <= INT_MAX):
        ids = tuple(seq)
    else:
        ids = tuple(_int(i, name) for i in seq)
    if len(set(ids)) != len(ids):
        raise ValueError(f"{name}: duplicate ids")
    return ids


def _counters(value: Any, name: str) -> dict[str, int]:
    if not isinstance(value, Mapping):
        raise TypeError(f"{name}: expected a mapping, got {type(value).__name__}")
    if len(value) > MAX_COUNTERS:
        raise ValueError(f"{name}: {len(value)} entries > {MAX_COUNTERS}")
    items = []
    for key, count in value.items():
        key = _text(key, f"{name} key", MAX_COUNTER_NAME_CHARS)
        if not key:
            raise ValueError(f"{name}: empty counter name")
        items.append((key, _int(count, f"{name}[{key!r}]")))
    return dict(sorted(items))


def _body(value: Any, name: str, depth: int = 1) -> GhsBody:
    return tuple(_body_item(item, name, depth) for item in _seq(value, name, GHS_MAX_LEN))


def _plain(item: Any, name: str) -> Any:
    """A GHS body item from Python code as int, float, None, list or tuple."""
    item = _scalar(item)
    if isinstance(item, int) and not isinstance(item, bool):
        return int(item)  # IntEnum
    if isinstance(item, float):
        return float(item)
    if item is None or isinstance(item, (list, tuple)):
        return item
    if hasattr(item, "tolist") and not isinstance(item, bool):
        return _seq(item, name, GHS_MAX_LEN)  # numpy array
    kind = type(item).__name__
    raise TypeError(f"{name}: expected an int, float, None or sequence, got {kind}")


def _body_item(item: Any, name: str, depth: int) -> Any:
    if item is not None and type(item) not in (int, float, list, tuple):
        item = _plain(item, name)
    if item is None:
        return None
    if type(item) is int:
        return _int(item, name, INT_MIN, INT_MAX)
    if type(item) is float:
        return _float(item, name)
    if depth >= GHS_MAX_DEPTH:
        raise ValueError(f"{name}: nested deeper than {GHS_MAX_DEPTH} levels")
    return _body(item, name, depth + 1)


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
    """Agent -> agent: envelope of one GHS message; ``common.ghs`` decodes ``body``."""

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


PROCESS_KINDS = ("agent", "target", "supervisor")


def _kind(value: Any, name: str) -> str:
    if value not in PROCESS_KINDS or type(value) is not str:
        raise ValueError(f"{name}: expected one of {PROCESS_KINDS}, got {_short(value)}")
    return value


def _payload(value: Any, name: str) -> bytes:
    if not isinstance(value, bytes | bytearray):
        raise TypeError(f"{name}: expected bytes, got {type(value).__name__}")
    if len(value) > MAX_PAYLOAD_BYTES:
        raise ValueError(f"{name}: {len(value)} bytes > {MAX_PAYLOAD_BYTES}")
    return bytes(value)


@dataclass(frozen=True, slots=True)
class Frame:
    """Link layer (``common.link``): one message on the directed link src -> dst of a round.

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
