"""The best-effort data plane: which data message of a step reaches its receiver (a pure function).

With ``faults.delivery = "best-effort"`` the data plane — beacons (``AgentPos``), target
positions sent to agents (``TargetPos``: importance functions, the network information model)
and rectangles (``Rect``: the service model) — is not retransmitted: a message is *lost* when
the link's loss is drawn, or *late* when its drawn latency exceeds the step's deadline.  The
control plane (``StepPrepare``, ``StepStart``, ``TargetPos`` to the supervisor, ``TargetRange``,
``Ghs``, ``Info``, ``Done``, ``Stop``) stays reliable.

``delivered(spec, seed, step, src, dst, kind)`` decides, from
``random.Random(f"{seed}/{step}/{src}/{dst}/{kind}")`` alone: never from arrival order, the
round (a redone step draws the same), the scheduling or a clock.  Two draws, u1 then u2: lost
iff u1 < loss of that directed link, late iff ``deadline_ms`` > 0 and
latency_ms + jitter_ms · u2 > deadline_ms, with the link's faults resolved as the link layer
resolves them (``FaultModel.for_link``: per link, else per process, else ``[faults]``).  The
sender does not send a message the channel drops (it counts it, ``besteffort.lost.<kind>``),
and the receiver evaluates the same function to know what it will not get: that stands for
waiting until the step's deadline, and keeps runs free of the wall clock.  Underneath, the link
layer stays reliable (its own loss and ARQ are unchanged).  The centralised simulator applies
the same function, so both runners give the same run.
"""

from __future__ import annotations

import random
from dataclasses import dataclass

from covtrack.common.protocol.faults import FaultModel, model_from_spec
from covtrack.common.types import Addr

DELIVERIES = ("reliable", "best-effort")
DATA_PLANE = frozenset({"AgentPos", "TargetPos", "Rect"})


def _name(addr: Addr) -> str:
    return f"{addr[0]}:{addr[1]}"


def _draws(seed: int, step: int, src: Addr, dst: Addr, kind: str) -> tuple[float, float]:
    rng = random.Random(f"{seed}/{step}/{_name(src)}/{_name(dst)}/{kind}")
    return rng.random(), rng.random()


def drop(model: FaultModel, deadline_ms: float, step: int, src: Addr, dst: Addr,
         kind: str) -> str | None:
    """Why the channel drops this message: ``"lost"``, ``"late"`` or None (delivered)."""
    if kind not in DATA_PLANE:
        return None
    faults = model.for_link(src, dst)
    u1, u2 = _draws(model.seed, step, src, dst, kind)
    if u1 < faults.loss:
        return "lost"
    if deadline_ms > 0.0 and faults.latency_ms + faults.jitter_ms * u2 > deadline_ms:
        return "late"
    return None


def delivered(spec, seed: int, step: int, src: Addr, dst: Addr, kind: str) -> bool:
    """Does the ``kind`` message of step ``step`` on the directed link src -> dst arrive?

    ``spec``: a scenario's ``[faults]`` table (``FaultSpec``), whose ``seed`` ``seed``
    replaces; a reliable spec delivers everything."""
    if spec.delivery != "best-effort":
        return True
    model = model_from_spec(spec)
    model = FaultModel(model.default, model.per_node, model.per_link, seed)
    return drop(model, spec.deadline_ms, step, src, dst, kind) is None


@dataclass(frozen=True, slots=True)
class Channel:
    """The best-effort channel of a run (``from_spec``: None when delivery is reliable)."""

    model: FaultModel
    deadline_ms: float
    max_age_steps: int

    @classmethod
    def from_spec(cls, spec) -> Channel | None:
        if spec.delivery != "best-effort":
            return None
        return cls(model_from_spec(spec), spec.deadline_ms, spec.max_age_steps)

    def delivered(self, step: int, src: Addr, dst: Addr, kind: str) -> bool:
        return self.why(step, src, dst, kind) is None

    def why(self, step: int, src: Addr, dst: Addr, kind: str) -> str | None:
        """``"lost"``, ``"late"`` or None (delivered): ``drop`` with this run's faults."""
        return drop(self.model, self.deadline_ms, step, src, dst, kind)


def passes(channel: Channel | None, step: int, src: Addr, dst: Addr, kind: str) -> bool:
    """``channel.delivered`` with None (reliable delivery) delivering everything."""
    return channel is None or channel.delivered(step, src, dst, kind)


def mutual(channel: Channel | None, step: int, agent_id: int, current) -> set[int]:
    """The senders of ``current`` (whose step-k beacon agent i got) that also got agent i's:
    the links both ends know, standing for a bidirectional HELLO handshake."""
    me = ("agent", agent_id)
    return {j for j in current if passes(channel, step, me, ("agent", j), "AgentPos")}
