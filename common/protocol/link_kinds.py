"""The link-layer kinds: ``Frame`` carries one encoded message on a directed link of a round,
``Ack`` acknowledges frames (``common.protocol.link``).  Re-exported by
``common.protocol.messages`` with the step protocol's kinds (``common.protocol.message_kinds``).
"""

from dataclasses import dataclass
from typing import Any, ClassVar

from covtrack.common.protocol.fields import (
    INT_MAX,
    MAX_PAYLOAD_BYTES,
    PROCESS_KINDS,
    _ids,
    _int,
    _kind,
    _payload,
    _set,
)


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
        seq, payload = self.seq, self.payload
        if (_plain_link(self) and type(seq) is int and 0 <= seq <= INT_MAX
                and type(payload) is bytes and len(payload) <= MAX_PAYLOAD_BYTES):
            return  # every field already what the converters below would make it
        _link_fields(self)
        _set(self, "seq", _int(seq, "seq"))
        _set(self, "payload", _payload(payload, "payload"))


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


def _plain_link(msg: Any) -> bool:
    """Are the link fields already normalised (plain ints in range, known kinds)?  The fast
    path of every frame and ack: ``_link_fields`` would leave them as they are."""
    rnd, src, dst, sk, dk = msg.round, msg.src, msg.dst, msg.src_kind, msg.dst_kind
    return (type(rnd) is int and type(src) is int and type(dst) is int
            and 0 <= rnd <= INT_MAX and 0 <= src <= INT_MAX and 0 <= dst <= INT_MAX
            and type(sk) is str and type(dk) is str
            and sk in PROCESS_KINDS and dk in PROCESS_KINDS)


def _link_fields(msg: Any) -> None:
    _set(msg, "round", _int(msg.round, "round"))
    for end in ("src", "dst"):
        _set(msg, f"{end}_kind", _kind(getattr(msg, f"{end}_kind"), f"{end}_kind"))
        _set(msg, end, _int(getattr(msg, end), end))
