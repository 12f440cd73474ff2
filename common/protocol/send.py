"""What a protocol state machine asks its shell to send: one message, to one process.

Shared by the step protocols (``common.protocol.barrier``, ``common.protocol.target``; the
agent's ``Send`` has the same first two fields).  Kept light — the target process imports it.
"""

from __future__ import annotations

from dataclasses import dataclass

from covtrack.common.protocol.messages import Message
from covtrack.common.types import Addr


@dataclass(frozen=True, slots=True)
class Send:
    """Send ``msg`` to ``dst`` in round ``round`` (None: the protocol's current round)."""

    dst: Addr
    msg: Message
    round: int | None = None
