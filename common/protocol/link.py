"""The link layer: seeded fault injection and reliable FIFO delivery, as pure state machines.

Every message between two processes travels as a ``Frame`` on one *directed link* (src → dst)
of one *round* (one attempt at one step, numbered by the supervisor: ``round_of(step, attempt)``).

``Injector`` — faults (``common.protocol.faults``: the fault fields, ``LinkFaults``,
``FaultModel``), applied where a frame arrives, per directed link and from a seed:
loss probability, latency (fixed + uniform jitter), duplication, reordering (a reordered frame
is held back by an extra delay so that later frames overtake it).  Acks cross the same faulty
links.  Each link draws from its own ``random.Random`` seeded by (seed, src, dst).

``Endpoint`` — reliability above it: selective-repeat ARQ per (round, peer) stream, on
whenever a fault is injected.  Sequence numbers, cumulative + selective acknowledgements
(delayed a little and batched, so an ack covers many frames), retransmission with exponential
backoff, de-duplication and re-ordering into FIFO order.  This gives GHS the reliable FIFO
channels it assumes, and no barrier waits forever on a lost message.  With no injected fault,
Zenoh's own reliable channel (TCP, RELIABLE, BLOCK) loses nothing: frames keep their sequence
numbers for de-duplication and ordering, but no acks are sent.  Streams of rounds older than
the current one are dropped (``advance``): a redone step starts from fresh streams, so a
respawned process needs no state.

Time is an argument (``now``, seconds); nothing here reads a clock.
"""

from __future__ import annotations

import heapq
import random
from collections import Counter
from dataclasses import dataclass, field

from covtrack.common.protocol.faults import (  # re-exported: the link layer's interface
    FaultModel,
    LinkFaults,
    model_from_spec,
    parse_addr,
    parse_kill,
)
from covtrack.common.protocol.messages import Ack, Frame
from covtrack.common.types import Addr

__all__ = ["ATTEMPTS_PER_STEP", "Addr", "Endpoint", "FaultModel", "Injector", "LinkFaults",
           "addr_of", "model_from_spec", "parse_addr", "parse_kill", "round_of", "step_of"]

ATTEMPTS_PER_STEP = 1000
MAX_SACK = 32


def round_of(step: int, attempt: int) -> int:
    """The round number of an attempt at a step (monotonic in (step, attempt))."""
    return step * ATTEMPTS_PER_STEP + attempt


def step_of(rnd: int) -> int:
    return rnd // ATTEMPTS_PER_STEP


def addr_of(kind: str, pid: int) -> Addr:
    return (kind, pid)


class Injector:
    """Faults on the frames arriving at one process."""

    def __init__(self, me: Addr, model: FaultModel):
        self.me, self.model = me, model
        self._rngs: dict[Addr, random.Random] = {}
        self._heap: list[tuple[float, int, Frame | Ack]] = []
        self._n = 0
        self.counters: Counter[str] = Counter()

    def _rng(self, src: Addr) -> random.Random:
        rng = self._rngs.get(src)
        if rng is None:
            rng = random.Random(f"{self.model.seed}/{src[0]}:{src[1]}/{self.me[0]}:{self.me[1]}")
            self._rngs[src] = rng
        return rng

    def arrive(self, frame: Frame | Ack, now: float) -> None:
        src = (frame.src_kind, frame.src)
        f = self.model.for_link(src, self.me)
        if f.none:
            self._push(now, frame)
            return
        rng = self._rng(src)
        if rng.random() < f.loss:
            self.counters["fault.lost"] += 1
            return
        copies = 2 if rng.random() < f.duplicate else 1
        self.counters["fault.duplicated"] += copies - 1
        for _ in range(copies):
            delay = f.latency_ms + rng.random() * f.jitter_ms
            if rng.random() < f.reorder:
                delay += f.jitter_ms + f.latency_ms + 1.0
                self.counters["fault.reordered"] += 1
            self._push(now + delay / 1e3, frame)

    def _push(self, t: float, frame) -> None:
        self._n += 1
        heapq.heappush(self._heap, (t, self._n, frame))

    def due(self, now: float) -> list[Frame | Ack]:
        out = []
        while self._heap and self._heap[0][0] <= now:
            out.append(heapq.heappop(self._heap)[2])
        return out

    def next_time(self) -> float | None:
        return self._heap[0][0] if self._heap else None


@dataclass
class _Out:
    """One unacknowledged frame."""

    frame: Frame
    due: float
    backoff: float


@dataclass
class _Stream:
    next_seq: int = 0  # sender side
    unacked: dict[int, _Out] = field(default_factory=dict)
    expected: int = 0  # receiver side: next in-order sequence number
    early: dict[int, bytes] = field(default_factory=dict)
    ack_due: float | None = None


class Endpoint:
    """Reliable FIFO delivery for one process, over per-(round, peer) streams."""

    def __init__(self, me: Addr, *, rto_s: float = 0.05, max_rto_s: float = 1.0,
                 ack_delay_s: float = 0.005, arq: bool = True):
        self.me, self.arq = me, arq
        self.rto_s, self.max_rto_s, self.ack_delay_s = rto_s, max_rto_s, ack_delay_s
        self.round = 0
        self._streams: dict[tuple[int, Addr], _Stream] = {}
        self.counters: Counter[str] = Counter()

    def _stream(self, rnd: int, peer: Addr) -> _Stream:
        st = self._streams.get((rnd, peer))
        if st is None:
            st = self._streams[(rnd, peer)] = _Stream()
        return st

    def advance(self, rnd: int) -> None:
        """Forget every stream of a round older than ``rnd`` (their step is over or redone)."""
        if rnd <= self.round:
            return
        self.round = rnd
        for key in [k for k in self._streams if k[0] < rnd]:
            del self._streams[key]

    def forget_peer(self, peer: Addr) -> None:
        """Drop every stream with ``peer`` (it was restarted and knows none of them)."""
        for key in [k for k in self._streams if k[1] == peer]:
            del self._streams[key]

    def send(self, rnd: int, dst: Addr, payload: bytes, now: float) -> Frame:
        st = self._stream(rnd, dst)
        fr = Frame(rnd, self.me[0], self.me[1], dst[0], dst[1], st.next_seq, payload)
        if self.arq:
            st.unacked[st.next_seq] = _Out(fr, now + self.rto_s, self.rto_s)
        st.next_seq += 1
        self.counters["link.data_sent"] += 1
        return fr

    def receive(self, fr: Frame | Ack, now: float) -> list[tuple[int, Addr, bytes]]:
        """Take an arriving frame; return the payloads now deliverable in order."""
        if (fr.dst_kind, fr.dst) != self.me:
            self.counters["link.misrouted"] += 1
            return []
        if fr.round < self.round:
            self.counters["link.stale_round"] += 1
            return []
        peer = (fr.src_kind, fr.src)
        st = self._stream(fr.round, peer)
        if isinstance(fr, Ack):
            self._on_ack(st, fr)
            return []
        if st.ack_due is None and self.arq:
            st.ack_due = now + self.ack_delay_s
        if fr.seq < st.expected or fr.seq in st.early:
            self.counters["link.duplicates"] += 1
            return []
        st.early[fr.seq] = fr.payload
        out = []
        while st.expected in st.early:
            out.append((fr.round, peer, st.early.pop(st.expected)))
            st.expected += 1
        if fr.seq >= st.expected:
            self.counters["link.out_of_order"] += 1
        return out

    def _on_ack(self, st: _Stream, ack: Ack) -> None:
        for seq in [s for s in st.unacked if s <= ack.cum or s in ack.sack]:
            del st.unacked[seq]

    def poll(self, now: float) -> list[Frame | Ack]:
        """Frames to (re)send now: due acknowledgements and due retransmissions."""
        out: list[Frame | Ack] = []
        for (rnd, peer), st in self._streams.items():
            if st.ack_due is not None and st.ack_due <= now:
                sack = tuple(sorted(st.early)[:MAX_SACK])
                out.append(Ack(rnd, self.me[0], self.me[1], peer[0], peer[1],
                               st.expected - 1, sack))
                st.ack_due = None
                self.counters["link.acks_sent"] += 1
            for o in st.unacked.values():
                if o.due <= now:
                    out.append(o.frame)
                    o.backoff = min(1.5 * o.backoff, self.max_rto_s)
                    o.due = now + o.backoff
                    self.counters["link.retransmits"] += 1
        return out

    def next_time(self) -> float | None:
        times = []
        for st in self._streams.values():
            if st.ack_due is not None:
                times.append(st.ack_due)
            times.extend(o.due for o in st.unacked.values())
        return min(times) if times else None

    def pending(self) -> int:
        return sum(len(st.unacked) for st in self._streams.values())
