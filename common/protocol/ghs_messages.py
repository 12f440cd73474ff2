"""GHS message kinds and their wire encoding (Gallager, Humblet, Spira, ACM TOPLAS 1983).

The messages of the paper's appendix — Connect, Initiate, Test, Accept, Reject, Report,
ChangeRoot — plus Halt (docs/ghs.md), each tagged with the step it belongs to; Report,
ChangeRoot and Connect also carry a count of the fragment's nodes (the early halt of
docs/ghs.md).  On the wire a
message is ``[kind, step, *fields]`` of plain ints, floats, None and lists (msgpack-ready);
``decode`` validates every field and raises ValueError naming the bad one.  Edge weights are
(distance, min id, max id), compared lexicographically, hence unique.  The node that exchanges
these messages is ``common.protocol.ghs.GhsNode``.  Several messages for one peer at one
moment travel in one envelope: ``encode_frames`` / ``decode_frame`` (a frame's body is one
message, or a list of up to ``BATCH_MAX`` messages).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from enum import IntEnum

Weight = tuple[float, int, int]


class State(IntEnum):
    """A node's state (SN in the paper); FIND and FOUND also travel in Initiate."""

    SLEEPING = 0
    FIND = 1
    FOUND = 2


@dataclass(frozen=True, slots=True)
class Connect:
    step: int
    level: int
    size: int = 0  # agents the sender's fragment is known to hold (0: not counted)


@dataclass(frozen=True, slots=True)
class Initiate:
    step: int
    level: int
    fragment: Weight
    state: State


@dataclass(frozen=True, slots=True)
class Test:
    step: int
    level: int
    fragment: Weight


@dataclass(frozen=True, slots=True)
class Accept:
    step: int


@dataclass(frozen=True, slots=True)
class Reject:
    step: int


@dataclass(frozen=True, slots=True)
class Report:
    step: int
    best: Weight | None  # None is the paper's infinity: no outgoing edge in the subtree
    size: int = 0  # the nodes of the subtree that took part in this search (the sender's too)


@dataclass(frozen=True, slots=True)
class ChangeRoot:
    step: int
    size: int = 0  # the fragment's counted nodes, from its core to the Connect's sender


@dataclass(frozen=True, slots=True)
class Halt:
    step: int


Message = Connect | Initiate | Test | Accept | Reject | Report | ChangeRoot | Halt


# -- wire format: [kind, step, *fields] of plain ints, floats, None and lists ------------------

KINDS: tuple[type, ...] = (Connect, Initiate, Test, Accept, Reject, Report, ChangeRoot, Halt)
_CODE = {cls: code for code, cls in enumerate(KINDS)}
_NAMES = {cls: tuple(f.name for f in fields(cls)) for cls in KINDS}  # in declaration order


def _plain(value: object) -> object:
    if value is None:
        return None
    if isinstance(value, tuple):
        return [float(value[0]), int(value[1]), int(value[2])]
    return int(value)


def encode(msg: Message) -> list:
    """A GHS message as a list of plain ints, floats, None and lists (for msgpack)."""
    return [_CODE[type(msg)], *(_plain(getattr(msg, n)) for n in _NAMES[type(msg)])]


def _is_int(v: object) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def natural(v: object, what: str) -> int:
    """``v`` if it is a non-negative int (not a bool); else ValueError naming ``what``."""
    if not _is_int(v) or v < 0:
        raise ValueError(f"{what}: expected a non-negative int, got {v!r}")
    return v


def _weight(v: object, what: str) -> Weight:
    if not isinstance(v, list | tuple) or len(v) != 3:
        raise ValueError(f"{what}: expected a weight [distance, min id, max id], got {v!r}")
    d, a, b = v
    if isinstance(d, bool) or not isinstance(d, int | float) or not math.isfinite(d) or d < 0:
        raise ValueError(f"{what}: distance must be a finite number >= 0, got {d!r}")
    if natural(a, what) >= natural(b, what):
        raise ValueError(f"{what}: weight ids must satisfy min id < max id, got {a!r}, {b!r}")
    return (float(d), a, b)


def check_link(i: int, j: int, w: object) -> Weight:
    """The weight of link i-j, normalised; ValueError unless it is (d >= 0, min id, max id)."""
    w = _weight(w, f"weight of link {i}-{j}")
    if w[1:] != (min(i, j), max(i, j)):
        raise ValueError(f"weight of link {i}-{j} must name ({min(i, j)}, {max(i, j)}), got {w}")
    return w


def _field(cls: type, name: str, v: object) -> object:
    if name == "fragment" or (name == "best" and v is not None):
        return _weight(v, f"{cls.__name__}.{name}")
    if name == "state":
        if v not in (State.FIND, State.FOUND) or not _is_int(v):
            raise ValueError(f"{cls.__name__}.{name}: expected {int(State.FIND)} (Find) or "
                             f"{int(State.FOUND)} (Found), got {v!r}")
        return State(v)
    if name == "best":
        return None
    if type(v) is int and v >= 0:
        return v  # step, level, size: a plain natural, the common case
    return natural(v, f"{cls.__name__}.{name}")


def decode(obj: object) -> Message:
    """Inverse of encode(); raises ValueError naming the bad field for anything malformed."""
    if not isinstance(obj, list | tuple) or not obj:
        raise ValueError(f"GHS message: expected a non-empty list, got {obj!r}")
    code = obj[0]
    if not _is_int(code) or not 0 <= code < len(KINDS):
        raise ValueError(f"GHS message: unknown kind {code!r}")
    cls = KINDS[code]
    names = _NAMES[cls]
    if len(obj) != 1 + len(names):
        raise ValueError(f"{cls.__name__}: expected {1 + len(names)} items "
                         f"[kind, {', '.join(names)}], got {len(obj)}")
    return cls(*(_field(cls, n, v) for n, v in zip(names, obj[1:], strict=True)))


# -- batching: several messages for one peer in one envelope ---------------------------------

BATCH_MAX = 16  # messages per envelope body (common.protocol.fields.GHS_MAX_LEN)


def encode_frames(msgs: list[Message]) -> list[list]:
    """The envelope bodies for ``msgs`` (in order, all for one peer): a lone message as itself
    (``encode``), several as lists of up to BATCH_MAX encoded messages, in order."""
    if len(msgs) == 1:
        return [encode(msgs[0])]
    return [[encode(m) for m in msgs[a:a + BATCH_MAX]] for a in range(0, len(msgs), BATCH_MAX)]


def decode_frame(obj: object) -> list[Message]:
    """Inverse of one ``encode_frames`` body: its messages, in order; ValueError naming the bad
    item (the whole body is refused: nothing of a malformed batch is delivered)."""
    if isinstance(obj, list | tuple) and obj and isinstance(obj[0], list | tuple):
        if len(obj) > BATCH_MAX:
            raise ValueError(f"GHS batch: {len(obj)} messages > {BATCH_MAX}")
        return [decode(item) for item in obj]
    return [decode(obj)]
