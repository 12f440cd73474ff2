"""What a protocol state machine asks its shell to do: send a message, and the supervisor's
other actions (``common.protocol.barrier``).

``Send`` is shared by the step protocols (``common.protocol.barrier``,
``common.protocol.target``; the agent's ``Send`` has the same first two fields).  Kept light —
the target process imports this module.
"""

from __future__ import annotations

from dataclasses import dataclass

from covtrack.common.protocol.messages import Done, Message
from covtrack.common.types import Addr, Point


@dataclass(frozen=True, slots=True)
class Send:
    """Send ``msg`` to ``dst`` in round ``round`` (None: the protocol's current round)."""

    dst: Addr
    msg: Message
    round: int | None = None


@dataclass(frozen=True, slots=True)
class Advance:
    """Streams of rounds older than ``round`` can go (``Endpoint.advance``)."""

    round: int


@dataclass(frozen=True, slots=True)
class Forget:
    """Drop every link-layer stream with ``who``: it was lost, a new process starts at seq 0."""

    who: Addr


@dataclass(frozen=True, slots=True)
class Respawn:
    """Start ``who`` again (the launcher kills the old process first if it still runs)."""

    who: Addr
    start: Point | None  # an agent's position when the step began; None for a target
    heading: float


@dataclass(frozen=True, slots=True)
class Wait:
    """Arm the one deadline: call ``on_timeout`` if it passes ``seconds`` from now."""

    seconds: float


@dataclass(frozen=True, slots=True)
class Started:
    """StepStart(step) is out (the shell runs its fault hooks, writes the previous step)."""

    step: int
    attempt: int


@dataclass(frozen=True, slots=True)
class Completed:
    """Step ``step`` is complete: its record and the Done messages, for the shell to write."""

    step: int
    record: dict  # the steps.jsonl record
    done: dict[int, Done]
    boundary: tuple[int, ...]


@dataclass(frozen=True, slots=True)
class End:
    """The run is over: every step is done (``error`` None) or it cannot go on."""

    error: str | None  # None: every step is done


Action = Send | Advance | Forget | Respawn | Wait | Started | Completed | End
