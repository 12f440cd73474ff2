"""Gallager–Humblet–Spira distributed minimum spanning tree, as a pure state machine.

Reference: R. G. Gallager, P. A. Humblet, P. M. Spira, "A Distributed Algorithm for
Minimum-Weight Spanning Trees", ACM TOPLAS 5(1):66-77, 1983 (the seed paper's
[Gallager-ACM_TPLS1983], proposed there to distribute its Algorithm "MST calculation").

The node follows the paper's appendix rule by rule (wake-up, Connect, Initiate, test, Test, Accept,
Reject, report, Report, change-root, ChangeRoot). Additions, all documented in docs/ghs.md:
``settled``, true once no edge of the node is Basic, when its tree links are final (when the core
finds no outgoing edge only the two core nodes halt, as in the paper, and every node is settled by
then); with ``total`` (the graph's node count) known, the early halt: Reports count the nodes of
each search, ChangeRoot and Connect carry the fragment's count, and two fragments that merge into
one holding every node broadcast Halt over the tree at once instead of searching for an edge there
is not; a step tag on every message (messages of another step are ignored and counted); deferred
messages kept in a list and retried only after a message has been handled, never re-queued in a
busy loop.
Edge weights are (distance, min id, max id), compared lexicographically, hence unique.  The
message kinds and their wire encoding are in ``common.protocol.ghs_messages`` (re-exported here).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from enum import IntEnum

from covtrack.common.protocol.ghs_messages import (
    KINDS,
    Accept,
    ChangeRoot,
    Connect,
    Halt,
    Initiate,
    Message,
    Reject,
    Report,
    State,
    Test,
    Weight,
    check_link,
    decode,
    decode_frame,
    encode,
    encode_frames,
    natural,
)

__all__ = [  # the message kinds and their encoding live in ghs_messages; importable from here
    "KINDS", "Accept", "ChangeRoot", "Connect", "Edge", "GhsNode", "Halt", "Initiate", "Message",
    "Outgoing", "Reject", "Report", "State", "Test", "Weight", "decode", "decode_frame", "encode",
    "encode_frames", "frames",
]


class Edge(IntEnum):
    """An adjacent edge's state (SE in the paper)."""

    BASIC = 0
    BRANCH = 1
    REJECTED = 2


@dataclass(frozen=True, slots=True)
class Outgoing:
    dst: int
    msg: Message


def frames(outs: list[Outgoing]) -> list[tuple[int, list]]:
    """(peer, envelope body) for the messages of one moment: one body per peer, its messages
    in order (``encode_frames``: a lone message as itself, else batches of up to 16)."""
    peers: dict[int, list[Message]] = {}
    for o in outs:
        peers.setdefault(o.dst, []).append(o.msg)
    return [(j, body) for j, msgs in peers.items() for body in encode_frames(msgs)]


def _lt(a: Weight | None, b: Weight | None) -> bool:
    """a < b, where None stands for infinity."""
    return a is not None and (b is None or a < b)


class GhsNode:
    """One node of GHS. Drive it with start() and handle(); it never does I/O."""

    def __init__(self, node_id: int, step: int, neighbours: Mapping[int, Weight],
                 total: int | None = None) -> None:
        """``total``: the number of nodes of the whole graph, if known (the early halt)."""
        self.node_id = natural(node_id, "node_id")
        self.total = None if total is None else natural(total, "total")
        self.size = 1  # the nodes of this node's subtree counted in the current search
        self.frag_size = 1  # the nodes its fragment is known to hold (a lower bound)
        self.step = natural(step, "step")
        self.neighbours = {j: check_link(node_id, j, w) for j, w in neighbours.items()}
        self._order = sorted(self.neighbours, key=self.neighbours.__getitem__)
        self._next_basic = 0  # edges never return to BASIC, so this index only advances
        self.edge = dict.fromkeys(self._order, Edge.BASIC)
        self.state, self.level, self.fragment = State.SLEEPING, 0, None
        self.in_branch: int | None = None
        self.best_edge: int | None = None
        self.best_wt: Weight | None = None
        self.test_edge: int | None = None
        self.find_count = 0
        self.halted = False
        self.early = False  # halted at a merge that held every node (the early halt)
        self.deferred: list[tuple[int, Message]] = []
        self.sent: Counter[str] = Counter()
        self.received: Counter[str] = Counter()
        self.deferrals: Counter[str] = Counter()  # messages that had to wait, by type
        self.stale = 0  # messages of another step, ignored
        self.dropped = 0  # messages from a node that is not a neighbour, ignored
        self._handlers: dict[type, Callable[[int, Message], list[Outgoing]]] = {
            Connect: self._on_connect, Initiate: self._on_initiate, Test: self._on_test,
            Accept: self._on_accept, Reject: self._on_reject, Report: self._on_report,
            ChangeRoot: self._on_change_root, Halt: self._on_halt,
        }

    @property
    def tree_neighbours(self) -> list[int]:
        """Ids across BRANCH edges, sorted; final once `settled` is True."""
        return sorted(j for j, s in self.edge.items() if s is Edge.BRANCH)

    @property
    def settled(self) -> bool:
        """No edge is left BASIC (or the node halted): `tree_neighbours` is final already.
        An edge leaves BASIC only for good, and a BRANCH edge is a minimum spanning tree edge
        and a REJECTED one is not; the node still answers the others' messages after it."""
        return self.halted or Edge.BASIC not in self.edge.values()

    def start(self) -> list[Outgoing]:
        """Spontaneous wake-up; does nothing if the node is already awake."""
        return self._wakeup() if self.state is State.SLEEPING else []

    def handle(self, src: int, msg: Message) -> list[Outgoing]:
        """Process one message from neighbour `src`; return the messages to send."""
        handler = self._handlers.get(type(msg))
        if handler is None:
            raise TypeError(f"not a GHS message: {msg!r}")
        if msg.step != self.step:
            self.stale += 1
            return []
        if src not in self.neighbours:
            self.dropped += 1
            return []
        self.received[type(msg).__name__] += 1
        out = self.start()
        if not self._ready(src, msg):
            self.deferred.append((src, msg))
            self.deferrals[type(msg).__name__] += 1
            return out
        out += handler(src, msg)
        return out + self._retry_deferred()

    # -- deferral ----------------------------------------------------------------------------

    def _ready(self, src: int, msg: Message) -> bool:
        """False for the three messages the paper makes wait."""
        if isinstance(msg, Connect):
            return msg.level < self.level or self.edge[src] is not Edge.BASIC
        if isinstance(msg, Test):
            return msg.level <= self.level
        if isinstance(msg, Report):
            return src != self.in_branch or self.state is not State.FIND
        return True

    def _retry_deferred(self) -> list[Outgoing]:
        """Handle deferred messages, oldest first, while some became ready; then stop."""
        out: list[Outgoing] = []
        while True:
            ready = next((k for k, (s, m) in enumerate(self.deferred) if self._ready(s, m)), None)
            if ready is None:
                return out
            src, msg = self.deferred.pop(ready)
            out += self._handlers[type(msg)](src, msg)

    # -- the paper's procedures ----------------------------------------------------------------

    def _send(self, dst: int, msg: Message) -> Outgoing:
        self.sent[type(msg).__name__] += 1
        return Outgoing(dst, msg)

    def _wakeup(self) -> list[Outgoing]:
        self.state, self.level, self.find_count = State.FOUND, 0, 0
        if not self._order:
            self.halted = True  # an isolated node is its own minimum spanning tree
            return []
        m = self._order[0]
        self.edge[m] = Edge.BRANCH
        return [self._send(m, Connect(self.step, 0, 1))]

    def _on_connect(self, src: int, msg: Connect) -> list[Outgoing]:
        if msg.level < self.level:  # absorb the lower-level fragment
            self.edge[src] = Edge.BRANCH
            if self.state is State.FIND:
                self.find_count += 1
            return [self._send(src, Initiate(self.step, self.level, self.fragment, self.state))]
        # same level, and we sent Connect on this edge too: merge into level + 1
        if self.total is not None and self.frag_size + msg.size == self.total:
            self.early = True  # every node is in the merged fragment: the tree is final
            return self._halt(exclude=src)
        return [self._send(src, Initiate(self.step, self.level + 1, self.neighbours[src],
                                         State.FIND))]

    def _on_initiate(self, src: int, msg: Initiate) -> list[Outgoing]:
        self.level, self.fragment, self.state = msg.level, msg.fragment, msg.state
        self.in_branch, self.best_edge, self.best_wt = src, None, None
        self.size = 1
        out = []
        for j in self._order:
            if j != src and self.edge[j] is Edge.BRANCH:
                out.append(self._send(j, msg))
                if msg.state is State.FIND:
                    self.find_count += 1
        return out + self._test() if msg.state is State.FIND else out

    def _test(self) -> list[Outgoing]:
        order, k = self._order, self._next_basic
        while k < len(order) and self.edge[order[k]] is not Edge.BASIC:
            k += 1
        self._next_basic = k
        if k < len(order):
            self.test_edge = order[k]
            return [self._send(self.test_edge, Test(self.step, self.level, self.fragment))]
        self.test_edge = None
        return self._report()

    def _on_test(self, src: int, msg: Test) -> list[Outgoing]:
        if msg.fragment != self.fragment:
            return [self._send(src, Accept(self.step))]
        if self.edge[src] is Edge.BASIC:
            self.edge[src] = Edge.REJECTED
        if self.test_edge != src:
            return [self._send(src, Reject(self.step))]
        return self._test()  # crossing Tests: each end takes the other's Test as a Reject

    def _on_accept(self, src: int, msg: Accept) -> list[Outgoing]:
        self.test_edge = None
        if _lt(self.neighbours[src], self.best_wt):
            self.best_edge, self.best_wt = src, self.neighbours[src]
        return self._report()

    def _on_reject(self, src: int, msg: Reject) -> list[Outgoing]:
        if self.edge[src] is Edge.BASIC:
            self.edge[src] = Edge.REJECTED
        return self._test()

    def _report(self) -> list[Outgoing]:
        if self.find_count == 0 and self.test_edge is None:
            self.state = State.FOUND
            return [self._send(self.in_branch, Report(self.step, self.best_wt, self.size))]
        return []

    def _on_report(self, src: int, msg: Report) -> list[Outgoing]:
        if src != self.in_branch:
            self.find_count -= 1
            self.size += msg.size
            if _lt(msg.best, self.best_wt):
                self.best_edge, self.best_wt = src, msg.best
            return self._report()
        if _lt(self.best_wt, msg.best):  # the best outgoing edge is on our side of the core
            self.frag_size = self.size + msg.size  # both sides of the core, counted
            return self._change_root()
        if msg.best is None and self.best_wt is None:  # no outgoing edge: the tree is final,
            self.halted = True  # and every node is settled already: no Halt to broadcast
        return []

    def _change_root(self) -> list[Outgoing]:
        j = self.best_edge
        if self.edge[j] is Edge.BRANCH:
            return [self._send(j, ChangeRoot(self.step, self.frag_size))]
        self.edge[j] = Edge.BRANCH
        return [self._send(j, Connect(self.step, self.level, self.frag_size))]

    def _on_change_root(self, src: int, msg: ChangeRoot) -> list[Outgoing]:
        self.frag_size = msg.size
        return self._change_root()

    def _halt(self, exclude: int) -> list[Outgoing]:
        self.halted = True
        return [self._send(j, Halt(self.step)) for j in self._order
                if j != exclude and self.edge[j] is Edge.BRANCH]

    def _on_halt(self, src: int, msg: Halt) -> list[Outgoing]:
        return [] if self.halted else self._halt(exclude=src)
