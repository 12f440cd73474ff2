"""The step protocol of an agent, as a pure state machine (docs/architecture.md, "One step k").

``AgentProtocol.handle(round, msg) -> list[Send]`` — no I/O, no clocks; the agent process only
delivers messages from the link layer and sends what comes out.  One step k for agent i, in the
round the supervisor started it with (``common.protocol.link.round_of(k, attempt)``):

1. ``StepStart(k)``: send the beacon ``AgentPos(k)`` (believed position) to every agent the
   radio medium links i with (``StepStart.in_range``, ``common.protocol.medium``).
2. Wait for the beacons of those agents, for ``Rect(k)`` if i is a boundary agent (fictitious
   boundaries), for every live target's ``TargetPos(k)`` (importance functions).
3. Radio model: only beacons from within r are used (the medium's links are a superset; the
   others, and those from outside its links, are counted and dropped).  Cao's criterion, W_i
   and C_i (``common.control.pipeline.sense``, as the centralised run).
4. GHS (``common.protocol.ghs``) over the r-links in the RNG (``ghs_rng``), held until it starts;
   weight (distance, min id, max id); one ``Ghs`` envelope per peer and moment (``ghs.frames``).
5. When GHS has settled its tree links (``GhsNode.settled``, mostly long before GHS has ended):
   the Ando limit with the tree neighbours, move (``pipeline.act``), ``Done(k)``; GHS goes on.

In the network information model (``tracking.information = "network"``) the supervisor sends no
``Rect`` and names no boundary agent; ``StepStart.targets`` are the targets within radio range,
whose ``TargetPos`` the agent waits for whatever the method. Step 3 keeps only the radio model
(``pipeline.listen``); when its tree links are settled the agent gathers Q(k) and the targets over
the tree (``Info``, the saturation of ``common.protocol.convergecast``), then decides whether it is
a boundary agent, covers (``pipeline.cover``), moves and reports what it knew in ``Done``.

Messages of a later round are held until it starts; those of an earlier round, or of the current
one after Done but for ``Ghs``, are stale and dropped. A ``StepStart`` of a new round for the same
step (a redo after a crash) rewinds the agent to where the step began; ``pose`` overrides it.
"""

from __future__ import annotations

from collections import Counter, defaultdict

from covtrack.common.control.knowledge import Known, heard_targets
from covtrack.common.control.lloyd import Params, believed_position, uses_network
from covtrack.common.control.memory import Memory, Received, receive
from covtrack.common.control.pipeline import Sensed, act, cover, links, listen
from covtrack.common.protocol import ghs, ghs_rng
from covtrack.common.protocol import messages as m
from covtrack.common.protocol.actions import Send
from covtrack.common.protocol.channel import mutual, passes
from covtrack.common.protocol.convergecast import Part, Saturation
from covtrack.common.types import SUPERVISOR, Addr, Point


def sender_ok(src: Addr, msg: m.Message) -> bool:
    """Does the link the message came over match who the message says sent it?"""
    if isinstance(msg, m.StepStart | m.Rect | m.Stop):
        return src == SUPERVISOR
    if isinstance(msg, m.TargetPos):
        return src == ("target", msg.target_id)
    if isinstance(msg, m.AgentPos):
        return src == ("agent", msg.agent_id)
    if isinstance(msg, m.Ghs | m.Info):
        return src == ("agent", msg.src)
    return False


class AgentProtocol:
    """Agent i's side of the step protocol."""

    def __init__(self, agent_id: int, position: Point, params: Params, heading: float = 0.0):
        self.id = agent_id
        self.pos, self.heading = position, heading
        self.params = params
        self.network = uses_network(params)  # the network information model
        self.round = self.step = -1
        self.finished = False  # Done sent for the current round
        self.counters: Counter[str] = Counter()
        self._future: dict[int, list[m.Message]] = defaultdict(list)
        self.memory = Memory()  # best effort: the last copies received (crosses steps)
        self._reset()

    def _reset(self) -> None:
        self.start: m.StepStart | None = None
        self.belief: Point = self.pos
        self.beacons: dict[int, Point] = {}
        self.targets: dict[int, Point] = {}
        self.rect: tuple[float, float, float, float] | None = None
        self.sensed: Sensed | None = None
        self.node: ghs.GhsNode | None = None
        self.ghs_held: list[m.Ghs] = []
        self.heard: dict[int, Point] | None = None  # the beacons from within r
        self.gather: Saturation | None = None  # network model: the saturation over the tree
        self.info_held: list[m.Info] = []
        self.rx: Received | None = None  # best effort: what this step received and recalled
        self.links: dict = {}  # GHS's weighted links (best effort: both current beacons got)
        self._awaits: tuple = (frozenset(), False, frozenset())  # ``_awaited`` of the step

    def status(self) -> str:
        """One line describing what the current step waits for (for logs)."""
        if self.start is None:
            return "waiting for StepStart"
        missing = sorted(set(self.start.in_range) - {self.id} - self.beacons.keys())
        ghs_state = "none" if self.node is None else "settled" if self.node.settled else "running"
        info = "" if self.gather is None else ", info " + (
            "known" if self.gather.result else f"heard from {sorted(self.gather.heard)}")
        return (f"round {self.round}: beacons missing {missing}, rect "
                f"{'ok' if self.rect else 'none'}, targets {len(self.targets)}, ghs {ghs_state}"
                f"{info}")

    # -- dispatch ---------------------------------------------------------------------------
    def handle(self, rnd: int, msg: m.Message) -> list[Send]:
        if rnd > self.round:
            if isinstance(msg, m.StepStart):
                return self._on_start(rnd, msg)
            self._future[rnd].append(msg)
            self.counters["held_future"] += 1
            return []
        if rnd < self.round or isinstance(msg, m.StepStart) or self.finished and msg.KIND != "Ghs":
            self.counters["stale"] += 1  # (GHS goes on after Done: the others may need it)
            return []
        return self._on_current(msg)

    def _on_current(self, msg: m.Message) -> list[Send]:
        if msg.step != self.step:
            self.counters["wrong_step"] += 1
            return []
        if isinstance(msg, m.AgentPos):
            if msg.agent_id == self.id or msg.agent_id not in self.start.in_range:
                self.counters["not_in_range"] += 1
                return []
            self.beacons[msg.agent_id] = msg.pos
        elif isinstance(msg, m.TargetPos):
            self.targets[msg.target_id] = msg.pos
        elif isinstance(msg, m.Rect):
            self.rect = msg.rect
        elif isinstance(msg, m.Ghs):
            return self._on_ghs(msg)
        elif isinstance(msg, m.Info):
            return self._on_info(msg)
        else:
            self.counters["unexpected"] += 1
            return []
        return self._progress()

    def _on_start(self, rnd: int, msg: m.StepStart) -> list[Send]:
        if msg.step == self.step:  # the step is redone: rewind to where it began
            self.pos, self.heading, self.memory = self._at_start
            self.counters["redone"] += 1
        if msg.pose is not None:  # where the world says it stands (its localisation)
            self.pos, self.heading = (msg.pose[0], msg.pose[1]), msg.pose[2]
        self._at_start = (self.pos, self.heading, self.memory)
        self._reset()
        self.round, self.step, self.start, self.finished = rnd, msg.step, msg, False
        for old in [r for r in self._future if r < rnd]:
            del self._future[old]
        self.belief = believed_position(self.pos, self.params, msg.step, self.id)
        self._awaits = self._awaited()
        beacon = m.AgentPos(msg.step, self.id, self.belief)
        out = [Send(("agent", j), beacon) for j in msg.in_range
               if j != self.id and self._sent(("agent", j), "AgentPos")]
        for held in self._future.pop(rnd, []):
            out += self.handle(rnd, held)
        return out + self._progress()

    # -- the best-effort data plane (common.protocol.channel) --------------------------------
    def _sent(self, dst, kind: str) -> bool:
        """Does the channel carry this agent's ``kind`` message to ``dst``?  If not, count it."""
        ch = self.params.channel
        why = None if ch is None else ch.why(self.step, ("agent", self.id), dst, kind)
        if why is not None:
            self.counters[f"besteffort.{why}.{kind}"] += 1
        return why is None

    def _wanted_targets(self) -> tuple[int, ...]:  # the targets whose positions it waits for
        return self.start.targets if self.params.method == "importance" or self.network else ()

    # -- the step ---------------------------------------------------------------------------
    def _ready(self) -> bool:
        beacons, rect, targets = self._awaits
        return beacons <= self.beacons.keys() and targets <= self.targets.keys() and not (
            rect and self.rect is None)

    def _awaited(self) -> tuple[frozenset[int], bool, frozenset[int]]:
        """What the step waits for (fixed by its StepStart): beacons, a ``Rect``?, targets:
        those the channel will carry (``channel.passes``, the same function as the sender's)."""
        ch, step, me = self.params.channel, self.step, ("agent", self.id)
        beacons = frozenset(j for j in self.start.in_range
                            if j != self.id and passes(ch, step, ("agent", j), me, "AgentPos"))
        rect = self.params.method == "boundaries" and self.id in self.start.boundary \
            and passes(ch, step, SUPERVISOR, me, "Rect")
        targets = frozenset(t for t in self._wanted_targets()
                            if passes(ch, step, ("target", t), me, "TargetPos"))
        return beacons, rect, targets

    def _receive(self) -> tuple[dict, dict[int, Point], object, bool]:
        """(beacons for coverage, for the tree, Q(k), boundary?); best effort: ``receive``."""
        ch, boundary = self.params.channel, self.id in self.start.boundary
        if ch is None:
            heard = listen(self.belief, self.beacons.items(), self.params)
            return heard, heard, self.rect, boundary
        rx = receive(self.memory, self.step, ch.max_age_steps,
                     [j for j in self.start.in_range if j != self.id], self.beacons,
                     wanted_targets=self._wanted_targets(), targets=self.targets,
                     boundary=boundary, rect=self.rect, recall_targets=not self.network)
        self.rx, self.memory, self.targets = rx, rx.memory, rx.targets
        heard = listen(self.belief, rx.beacons.items(), self.params)
        both = mutual(ch, self.step, self.id, rx.current) & heard.keys()
        return heard, {j: heard[j] for j in sorted(both)}, rx.rect, rx.boundary

    def _progress(self) -> list[Send]:
        if self.node is None:
            return self._compute() if self._ready() else []
        if not self.node.settled or self.finished:
            return []
        if not self.network:
            return self._finish()
        if self.gather is None:
            return self._gather()
        return self._finish() if self.gather.result is not None else []

    def _compute(self) -> list[Send]:
        self.heard, tree_links, rect, boundary = self._receive()
        self.counters["beyond_radio"] += len(self.beacons) - len(tree_links)
        if not self.network:
            targets = [self.targets[t] for t in sorted(self.targets)]
            self.sensed = cover(self.belief, self.heard, rect, boundary, targets, self.params)
        self.links = ghs_rng.rng_links(links(self.id, self.belief, tree_links), tree_links,
                                       ghs_rng.linked_by(self.params.channel, self.step))
        total = None if self.network else len(self.start.live)  # the early halt's count
        self.node = ghs.GhsNode(self.id, self.step, self.links, total)
        outs = self.node.start()
        held, self.ghs_held = self.ghs_held, []
        outs += [o for g in held for o in self._deliver(g)]
        return self._wrap(outs) + self._progress()

    def _on_ghs(self, msg: m.Ghs) -> list[Send]:
        if msg.dst != self.id:
            self.counters["misrouted"] += 1
            return []
        if self.node is None:
            self.ghs_held.append(msg)
            return []
        return self._wrap(self._deliver(msg)) + self._progress()

    def _deliver(self, msg: m.Ghs) -> list[ghs.Outgoing]:
        if msg.src not in self.links:
            self.counters["beyond_radio"] += 1
            return []
        try:
            body = ghs.decode_frame(msg.body)
        except ValueError:
            self.counters["rejected_ghs"] += 1
            return []
        return [o for b in body for o in self.node.handle(msg.src, b)]

    def _wrap(self, outs: list[ghs.Outgoing]) -> list[Send]:
        return [Send(("agent", j), m.Ghs(self.step, self.id, j, tuple(body)))
                for j, body in ghs.frames(outs)]

    # -- the network information model: gather Q(k) and the targets over the tree -------------
    def _gather(self) -> list[Send]:
        """GHS halted: start the saturation over the tree with what this agent heard itself."""
        heard = heard_targets(self.belief, self.targets.items(), self.params.comm_radius)
        self.counters["beyond_radio"] += len(self.targets) - len(heard)
        self.gather = Saturation(Known.own(self.belief, heard), self.node.tree_neighbours)
        out = self._parts(self.gather.start())
        held, self.info_held = self.info_held, []
        for info in held:
            out += self._on_info(info, progress=False)
        return out + self._progress()

    def _on_info(self, msg: m.Info, progress: bool = True) -> list[Send]:
        if msg.dst != self.id:
            self.counters["misrouted"] += 1
            return []
        if self.gather is None:
            self.info_held.append(msg)
            return []
        known = Known(msg.rect, tuple(zip(msg.target_ids, msg.target_pos, strict=True)))
        try:
            out = self._parts(self.gather.handle(msg.src, msg.final, known))
        except ValueError:
            self.counters["rejected_info"] += 1
            return []
        return out + self._progress() if progress else out

    def _parts(self, parts: list[Part]) -> list[Send]:
        return [Send(("agent", p.dst), m.Info(self.step, self.id, p.dst, p.final, p.known.rect,
                                              p.known.target_ids,
                                              tuple(p.known.target_positions())))
                for p in parts]

    def _finish(self) -> list[Send]:
        knowledge = None
        if self.network:
            own, known = self.gather.own, self.gather.result
            boundary = (self.params.method == "boundaries"
                        and known.is_boundary(self.belief, self.params.sensing_radius))
            self.sensed = cover(self.belief, self.heard, known.rect, boundary,
                                known.target_positions(), self.params)
            knowledge = (own, known)
        counts = None if self.rx is None else (self.rx.missing, self.rx.stale)
        out = act(self.pos, self.heading, self.sensed, self.node.tree_neighbours, self.params,
                  knowledge, counts)
        done = m.Done(self.step, self.id, counters=dict(self.counters), **out.report())
        self.pos, self.heading, self.finished = out.goal, out.heading, True
        return [Send(SUPERVISOR, done)]
