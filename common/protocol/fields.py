"""Field converters of the message schema (``common.protocol.messages``).

Each takes a value from the wire (or from code building a message) and returns it normalised —
Python ints, floats, bools, str, bytes and tuples — or raises TypeError / ValueError naming the
field; ``common.protocol.messages.decode`` turns those into ``DecodeError``.  Bounds (sizes, int
range, finite floats) are checked here, so an invalid message cannot be built.
"""

import math
from collections.abc import Mapping
from typing import Any

from covtrack.common.types import PROCESS_KINDS, Point

MAX_PAYLOAD_BYTES = 4 * 1024 * 1024  # above the largest valid message (~2 MB)
MAX_POLYGON_VERTICES = 4096
MAX_IDS = 100_000
MAX_REASON_CHARS = 200
MAX_COUNTERS = 256
MAX_COUNTER_NAME_CHARS = 64
GHS_MAX_DEPTH = 3
GHS_MAX_LEN = 16
INT_MIN, INT_MAX = -(2**63), 2**63 - 1

GhsBody = tuple[Any, ...]  # ints, floats, None and such tuples, <= GHS_MAX_DEPTH deep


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
    out = []
    for item in _seq(value, name, GHS_MAX_LEN):  # plain ints and floats inline, the rest below
        kind = type(item)
        if not ((kind is int and INT_MIN <= item <= INT_MAX) or (kind is float and
                                                                  math.isfinite(item))):
            item = _body_item(item, name, depth)
        out.append(item)
    return tuple(out)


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
