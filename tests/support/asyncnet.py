"""In-memory asynchronous network: seeded discrete-event delivery over FIFO links, for tests.

The model is the one Gallager, Humblet and Spira (ACM TOPLAS 1983, Section 1) assume: every
directed link delivers its messages in order, after a finite but arbitrary delay. Here each
directed link gets a latency scale (log-normal) and each message an exponential delay times that
scale; a message is never delivered before an earlier one on the same link. Spontaneous wake-ups
happen at uniform random times. All draws come from one `random.Random(seed)`, so a seed replays
a run exactly: `run(fresh_nodes, trace.seed)` gives an equal Trace.

Causal depth is a Lamport (1978) clock counting messages: a spontaneous send has depth 1, and a
message sent by a node has depth 1 + the largest depth that node has received so far (equal to
"1 + the depth of the message being handled" unless an older, deeper message was deferred).
`Trace.longest_chain` is the longest causal chain of messages of the run.

Nodes are duck-typed: `start() -> list[out]`, `handle(src, msg) -> list[out]`, where each `out`
has `.dst` and `.msg`. `inject` delivers a notification that travels on no link (a test's own
events: liveliness changes, timers); `src` may then name no node.
"""

from __future__ import annotations

import heapq
import random
from collections import Counter
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any, Protocol


class Node(Protocol):
    def start(self) -> list[Any]: ...

    def handle(self, src: int, msg: Any) -> list[Any]: ...


@dataclass(frozen=True, slots=True)
class Event:
    """One step of a run: a delivery of `msg` from `src` to `dst`, or a wake-up (src None)."""

    time: float
    dst: int
    src: int | None
    msg: Any
    depth: int  # the delivered message's causal depth; 0 for a wake-up


@dataclass(frozen=True)
class Trace:
    seed: int
    events: tuple[Event, ...]
    sent_by_type: dict[str, int]
    longest_chain: int

    @property
    def messages(self) -> int:
        return sum(self.sent_by_type.values())

    @property
    def deliveries(self) -> list[tuple[int, int, Any]]:
        """(src, dst, msg) in delivery order, without wake-ups and times."""
        return [(e.src, e.dst, e.msg) for e in self.events if e.src is not None]


class AsyncNetwork:
    """A seeded scheduler; call wake() for the spontaneous starters, then run()."""

    def __init__(self, nodes: Mapping[int, Node], seed: int, *, link_sigma: float = 1.0,
                 wake_spread: float = 1.0) -> None:
        self.nodes, self.seed = nodes, seed
        self.link_sigma, self.wake_spread = link_sigma, wake_spread
        self._rng = random.Random(seed)
        self._queue: list[tuple[float, int, int, int | None, Any, int]] = []
        self._seq = 0
        self._last: dict[tuple[int, int], float] = {}  # latest delivery time per directed link
        self._scale: dict[tuple[int, int], float] = {}
        self._clock = dict.fromkeys(nodes, 0)
        self._events: list[Event] = []
        self._sent: Counter[str] = Counter()
        self._longest = 0
        self.now = 0.0

    def wake(self, node_ids: Iterable[int]) -> None:
        """Schedule a spontaneous wake-up of each node at a random time in [0, wake_spread]."""
        for i in sorted(node_ids):
            self._push(self._rng.uniform(0.0, self.wake_spread), i, None, None, 0)

    def inject(self, delay: float, dst: Any, src: Any, msg: Any) -> None:
        """Deliver `msg` to `dst` from `src` at now + `delay`, outside every link: no FIFO
        order with link messages, causal depth 0."""
        if delay < 0:
            raise ValueError(f"negative delay {delay}")
        self._push(self.now + delay, dst, src, msg, 0)

    def run(self, max_events: int = 10_000_000) -> Trace:
        """Deliver until no message is in flight; return the record of the run."""
        while self._queue:
            if len(self._events) >= max_events:
                raise RuntimeError(f"no quiescence after {max_events} events (seed={self.seed})")
            self.now, _, dst, src, msg, depth = heapq.heappop(self._queue)
            self._events.append(Event(self.now, dst, src, msg, depth))
            node = self.nodes[dst]
            self._clock[dst] = max(self._clock[dst], depth)
            out = node.start() if src is None else node.handle(src, msg)
            self._emit(dst, out)
        return Trace(self.seed, tuple(self._events), dict(self._sent), self._longest)

    def _emit(self, src: int, outgoing: list[Any]) -> None:
        depth = self._clock[src] + 1
        for out in outgoing:
            if out.dst not in self.nodes:
                raise ValueError(f"node {src} sent to unknown node {out.dst} (seed={self.seed})")
            link = (src, out.dst)
            if link not in self._scale:
                self._scale[link] = self._rng.lognormvariate(0.0, self.link_sigma)
            t = max(self.now + self._scale[link] * self._rng.expovariate(1.0),
                    self._last.get(link, 0.0))
            self._last[link] = t
            self._push(t, out.dst, src, out.msg, depth)
            self._sent[type(out.msg).__name__] += 1
            self._longest = max(self._longest, depth)

    def _push(self, t: float, dst: int, src: int | None, msg: Any, depth: int) -> None:
        # seq breaks time ties in send order, which keeps each link FIFO
        heapq.heappush(self._queue, (t, self._seq, dst, src, msg, depth))
        self._seq += 1


def run(nodes: Mapping[int, Node], seed: int, wake: Iterable[int] | None = None,
        **options: float) -> Trace:
    """Wake `wake` (default: every node) spontaneously and run to quiescence."""
    net = AsyncNetwork(nodes, seed, **options)
    net.wake(nodes if wake is None else wake)
    return net.run()
