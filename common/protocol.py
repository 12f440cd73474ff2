"""The step protocol of an agent, as a pure state machine (ARCHITECTURE.md, "One step k").

``AgentProtocol.handle(msg) -> list[Send]`` — no I/O, no clocks; the agent process only delivers
messages from Zenoh and publishes what comes out.  One step k for agent i:

1. ``StepStart(k)`` (supervisor): beacon ``AgentPos(k)`` with the believed position.
2. Wait for the beacons of every other live agent, for ``Rect(k)`` if i is a boundary agent
   (fictitious boundaries), for every ``TargetPos(k)`` (importance functions).
3. Radio model: only beacons from within r are used (the others are counted and dropped).
   Cao's criterion, W_i and C_i (``common.lloyd.coverage``).
4. GHS (``common.ghs``) with the r-neighbours, edge weight (distance, min id, max id); GHS
   messages of step k that arrive before the node can start are held and delivered at start.
5. When GHS halts: the Ando limit with the tree neighbours, move, send ``Done(k)``.

Messages of a later step are held until that step starts; messages of an earlier step (or of
the current step once it is done) are counted as stale and dropped.
"""

from __future__ import annotations

from collections import Counter, defaultdict
from dataclasses import dataclass

from common import ghs
from common import messages as m
from common.lloyd import (
    Coverage,
    Params,
    believed_position,
    coverage,
    heard_within,
    next_position,
    region_for,
)
from common.mst import edge_weight

Point = tuple[float, float]


@dataclass(frozen=True, slots=True)
class Send:
    """One outgoing message: ``channel`` names the key family (``common.topics``)."""

    channel: str  # "beacon" | "inbox" | "done" | "target_pos"
    msg: m.Message
    to: int | None = None  # inbox: the receiving agent


class AgentProtocol:
    """Agent i's side of the step protocol."""

    def __init__(self, agent_id: int, position: Point, params: Params, n_targets: int,
                 heading: float = 0.0):
        self.id = agent_id
        self.pos = position
        self.heading = heading
        self.params = params
        self.n_targets = n_targets
        self.step = -1
        self.done_step = -1
        self.counters: Counter[str] = Counter()
        self._future: dict[int, list[m.Message]] = defaultdict(list)
        self._reset()

    def _reset(self) -> None:
        self.start: m.StepStart | None = None
        self.belief: Point = self.pos
        self.beacons: dict[int, Point] = {}
        self.targets: dict[int, Point] = {}
        self.rect: tuple[float, float, float, float] | None = None
        self.cov: Coverage | None = None
        self.node: ghs.GhsNode | None = None
        self.heard: dict[int, Point] = {}
        self.ghs_held: list[m.Ghs] = []

    def status(self) -> str:
        """One line describing what the current step waits for (for logs)."""
        if self.start is None:
            return "waiting for StepStart"
        missing = sorted(set(self.start.live) - {self.id} - self.beacons.keys())
        return (f"beacons missing {missing}, rect {'ok' if self.rect else 'none'}, "
                f"targets {len(self.targets)}/{self.n_targets}, "
                f"ghs {'none' if self.node is None else ('halted' if self.node.halted else 'running')}")

    # -- dispatch ---------------------------------------------------------------------------
    def handle(self, msg: m.Message) -> list[Send]:
        if isinstance(msg, m.Stop):
            return []
        k = msg.step
        if k > self.step and not (isinstance(msg, m.StepStart) and k == self.done_step + 1):
            self._future[k].append(msg)
            self.counters["held_future"] += 1
            return []
        if isinstance(msg, m.StepStart):
            return self._on_start(msg) if k > self.step else self._stale()
        if k < self.step or self.done_step == self.step:
            return self._stale()
        return self._on_current(msg)

    def _stale(self) -> list[Send]:
        self.counters["stale"] += 1
        return []

    def _on_current(self, msg: m.Message) -> list[Send]:
        if isinstance(msg, m.AgentPos):
            if msg.agent_id != self.id and msg.agent_id in self.start.live:
                self.beacons[msg.agent_id] = msg.pos
        elif isinstance(msg, m.TargetPos):
            self.targets[msg.target_id] = msg.pos
        elif isinstance(msg, m.Rect):
            self.rect = msg.rect
        elif isinstance(msg, m.Ghs):
            return self._on_ghs(msg)
        else:
            self.counters["unexpected"] += 1
            return []
        return self._progress()

    def _on_start(self, msg: m.StepStart) -> list[Send]:
        self._reset()
        self.step, self.start = msg.step, msg
        self.belief = believed_position(self.pos, self.params, msg.step, self.id)
        out = [Send("beacon", m.AgentPos(msg.step, self.id, self.belief))]
        for held in self._future.pop(msg.step, []):
            out += self.handle(held)
        return out + self._progress()

    # -- the step ---------------------------------------------------------------------------
    def _ready(self) -> bool:
        others = set(self.start.live) - {self.id}
        if not others <= self.beacons.keys():
            return False
        if self.params.method == "boundaries" and self.id in self.start.boundary:
            if self.rect is None:
                return False
        return not (self.params.method == "importance" and len(self.targets) < self.n_targets)

    def _progress(self) -> list[Send]:
        if self.node is None:
            if not self._ready():
                return []
            return self._compute()
        if self.node.halted and self.done_step < self.step:
            return self._finish()
        return []

    def _compute(self) -> list[Send]:
        p, r = self.belief, self.params.comm_radius
        heard = heard_within(p, self.beacons.items(), r)
        self.counters["beyond_radio"] += len(self.beacons) - len(heard)
        self.heard = dict(heard)
        rect = self.rect if self.id in self.start.boundary else None
        targets = [self.targets[t] for t in sorted(self.targets)]
        self.cov = coverage(p, heard, region_for(self.params.method, self.params.area, rect),
                            targets, self.params)
        links = {j: edge_weight(self.id, p, j, q) for j, q in heard}
        self.node = ghs.GhsNode(self.id, self.step, links)
        out = self._wrap(self.node.start())
        held, self.ghs_held = self.ghs_held, []
        for g in held:
            out += self._deliver(g)
        return out + self._progress()

    def _on_ghs(self, msg: m.Ghs) -> list[Send]:
        if msg.dst != self.id:
            self.counters["misrouted"] += 1
            return []
        if self.node is None:
            self.ghs_held.append(msg)
            return []
        return self._deliver(msg) + self._progress()

    def _deliver(self, msg: m.Ghs) -> list[Send]:
        if msg.src not in self.heard:
            self.counters["beyond_radio"] += 1
            return []
        try:
            body = ghs.decode(list(msg.body))
        except ValueError:
            self.counters["rejected_ghs"] += 1
            return []
        return self._wrap(self.node.handle(msg.src, body))

    def _wrap(self, outs: list[ghs.Outgoing]) -> list[Send]:
        return [Send("inbox", m.Ghs(self.step, self.id, o.dst, tuple(ghs.encode(o.msg))), o.dst)
                for o in outs]

    def _finish(self) -> list[Send]:
        tree = self.node.tree_neighbours
        partners = [self.heard[j] for j in tree]
        goal, reached, heading = next_position(self.pos, self.belief, self.cov.centroid, partners,
                                               self.heading, self.params)
        done = m.Done(
            self.step, self.id, self.pos, goal, self.cov.centroid, tuple(self.cov.outline()),
            self.cov.voronoi, tuple(tree), self.id in self.start.boundary,
            dict(self.counters), heading if self.params.unicycle is not None else None,
        )
        self.pos, self.heading, self.done_step = reached, heading, self.step
        return [Send("done", done)]
