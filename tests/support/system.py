"""The whole distributed system in memory: the supervisor's ``Barrier``, one ``AgentProtocol``
per agent and one ``TargetProtocol`` per target over the seeded asynchronous network
(``tests.support.asyncnet``: FIFO links, arbitrary delays), with crashes and respawns.

What the Zenoh shells do is played here: every message travels as ``Wire(round, msg)`` on the
link between two processes; liveliness changes reach the supervisor as ``Presence``
notifications after a random delay (``AsyncNetwork.inject``); the barrier's ``Respawn`` starts
a fresh protocol object where the barrier says (an agent where it stood when the step began);
the barrier's one deadline passes when nothing is in flight any more (timeouts only detect
faults, so a run without a hang never sees one).  ``Advance`` and ``Forget`` concern the link
layer, which this network replaces (it is reliable and FIFO).

A ``Crash(who, step, after)`` kills a process when it takes its ``after``-th message of step
``step``; it vanishes (its token goes, the supervisor hears of it) or, with ``hang``, goes
silent.  Messages in flight to a dead process are dropped; those still in flight when it is
respawned reach the new process, as retransmissions would.
"""

from __future__ import annotations

import math
import random
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

from covtrack.common.centralized import initial_state, simulate_step
from covtrack.common.control.lloyd import Params, believed_position, heard_within
from covtrack.common.protocol import actions as act
from covtrack.common.protocol import messages as m
from covtrack.common.protocol.agent import AgentProtocol, sender_ok
from covtrack.common.protocol.barrier import Barrier
from covtrack.common.protocol.target import TargetProtocol
from covtrack.common.types import SUPERVISOR, Addr
from tests.support.asyncnet import AsyncNetwork

LIVELINESS = ("liveliness", 0)  # the sender of Presence notifications (no link)
TIMER = ("timer", 0)  # the sender of the barrier's deadline


@dataclass(frozen=True, slots=True)
class Wire:
    round: int
    msg: m.Message


@dataclass(frozen=True, slots=True)
class Out:
    dst: Addr
    msg: Any


@dataclass(frozen=True, slots=True)
class Presence:
    who: Addr
    alive: bool


@dataclass(frozen=True, slots=True)
class Crash:
    who: Addr
    step: int
    after: int  # dies on taking its after-th message of this step (1 = the first)
    hang: bool = False  # stay silent instead of vanishing


class Process:
    """An agent or target process: a protocol object that may crash and be replaced."""

    def __init__(self, system: System, who: Addr, proto):
        self.system, self.who, self.proto = system, who, proto
        self.dead, self.crash = False, None
        self.taken = Counter()  # messages taken per step (for crashes)
        self.finished: set[int] = set()  # rounds in which this agent sent its Done
        self.dropped = 0

    def start(self) -> list[Out]:
        return []

    def handle(self, src: Addr, wire: Wire) -> list[Out]:
        if self.dead:
            self.dropped += 1
            return []
        self.taken[wire.msg.step] += 1
        c = self.crash
        if c is not None and wire.msg.step == c.step and self.taken[c.step] >= c.after:
            self.crash, self.dead = None, True
            self.system.died(self.who, c.hang)
            return []
        if self.who[0] == "target":
            return [Out(s.dst, Wire(s.round, s.msg)) for s in self.proto.handle(src, wire.round,
                                                                                 wire.msg)]
        if not sender_ok(src, wire.msg):
            raise AssertionError(f"{self.who}: {wire.msg.KIND} from {src}")
        outs = self.proto.handle(wire.round, wire.msg)
        if self.proto.finished:
            self.finished.add(self.proto.round)
        self.system.sent.update((s.msg.KIND, s.msg.step) for s in outs)
        return [Out(s.dst, Wire(self.proto.round, s.msg)) for s in outs]


class SupervisorNode:
    """The barrier and what its shell does with its actions."""

    def __init__(self, system: System, bar: Barrier):
        self.system, self.bar = system, bar
        self.records: dict[int, dict] = {}
        self.done: dict[int, dict[int, m.Done]] = {}
        self.actions: list[act.Action] = []
        self.end: act.End | None = None
        self.armed = False

    def start(self) -> list[Out]:
        return self.run(self.bar.start())

    def handle(self, src: Addr, msg: Any) -> list[Out]:
        now = self.system.net.now
        if src == LIVELINESS:
            return self.run(self.bar.on_alive(msg.who) if msg.alive
                            else self.bar.on_lost(msg.who, now))
        if src == TIMER:
            self.armed = False
            return self.run(self.bar.on_timeout(now))
        return self.run(self.bar.handle(src, msg.round, msg.msg))

    def run(self, actions: list[act.Action]) -> list[Out]:
        out = []
        for a in actions:
            self.actions.append(a)
            if isinstance(a, act.Send):
                out.append(Out(a.dst, Wire(a.round, a.msg)))
            elif isinstance(a, act.Wait):
                self.armed = True
            elif isinstance(a, act.Respawn):
                self.system.respawn(a)
            elif isinstance(a, act.Completed):
                assert a.step not in self.records, f"step {a.step} completed twice"
                self.records[a.step], self.done[a.step] = a.record, a.done
            elif isinstance(a, act.End):
                self.end, self.armed = a, False
        return out


@dataclass
class System:
    """One run of a scenario in memory; ``run()`` goes to the end and returns the records."""

    sc: Any
    seed: int
    crashes: list[Crash] = field(default_factory=list)
    link_sigma: float = 1.0
    can_respawn: bool = True

    def __post_init__(self) -> None:
        self.params = Params.from_scenario(self.sc)
        self.rng = random.Random(f"system/{self.seed}")
        self.sup = SupervisorNode(self, Barrier(self.sc, self.params,
                                                  can_respawn=self.can_respawn))
        self.procs: dict[Addr, Process] = {}
        for i, p in enumerate(self.sc.agents.positions):
            self.procs[("agent", i)] = Process(self, ("agent", i), self._agent(i, tuple(p), 0.0))
        for t in range(self.sc.n_targets):
            self.procs[("target", t)] = Process(self, ("target", t), self._target(t))
        for c in self.crashes:
            self.procs[c.who].crash = c
        self.net = AsyncNetwork({SUPERVISOR: self.sup, **self.procs}, self.seed,
                                link_sigma=self.link_sigma, wake_spread=0.0)
        self.hung: set[Addr] = set()
        self.sent: Counter[tuple[str, int]] = Counter()  # agents' messages by (kind, step)

    def _agent(self, i: int, start, heading: float) -> AgentProtocol:
        return AgentProtocol(i, start, self.params, heading)

    def _target(self, t: int) -> TargetProtocol:
        return TargetProtocol.from_scenario(self.sc, t)

    def _notify(self, who: Addr, alive: bool, after: float = 0.0) -> None:
        self.net.inject(after + self.rng.uniform(0.01, 2.0), SUPERVISOR, LIVELINESS,
                        Presence(who, alive))

    def died(self, who: Addr, hang: bool) -> None:
        if hang:
            self.hung.add(who)
        else:
            self._notify(who, False)

    def respawn(self, a: act.Respawn) -> None:
        """The launcher: kill the old process if it still runs, start a fresh one."""
        proc = self.procs[a.who]
        if a.who in self.hung or not proc.dead:  # still there: killing it drops its token
            self.hung.discard(a.who)
            self.net.inject(0.0, SUPERVISOR, LIVELINESS, Presence(a.who, False))
        kind, pid = a.who
        proc.proto = self._agent(pid, a.start, a.heading) if kind == "agent" else self._target(pid)
        proc.dead = False
        self._notify(a.who, True, after=0.01)

    def run(self, max_timeouts: int = 50) -> dict[int, dict]:
        """Deliver until the barrier ends; at quiescence, the barrier's deadline passes."""
        self.net.wake([SUPERVISOR])
        for who in sorted(self.procs):
            self._notify(who, True)
        for _ in range(max_timeouts):
            self.net.run()
            if self.sup.end is not None:
                return self.sup.records
            assert self.sup.armed, f"seed {self.seed}: stuck, {self.sup.bar.status()}"
            self.net.inject(0.0, SUPERVISOR, TIMER, None)
        raise AssertionError(f"seed {self.seed}: {max_timeouts} timeouts, {self.sup.bar.status()}")


def central(sc) -> list[dict]:
    """The records of the centralised run of ``sc`` (the reference)."""
    params, st, out = Params.from_scenario(sc), initial_state(sc), []
    for _ in range(sc.run.steps):
        rec, st = simulate_step(sc, params, st)
        out.append(rec)
    return out


def beacon_pairs(record: dict, params: Params) -> int:
    """Brute force: the ordered pairs (i, j) of a step record whose believed positions are
    within r by the receiver's own test (``lloyd.heard_within``), i.e. the beacons it uses."""
    k = record["step"]
    b = [believed_position(tuple(a["pos"]), params, k, a["id"]) for a in record["agents"]]
    others = [[(y, q) for y, q in enumerate(b) if y != x] for x in range(len(b))]
    return sum(len(heard_within(b[x], others[x], params.comm_radius)) for x in range(len(b)))


def _close(a, b, tol: float) -> bool:
    if a is None or b is None:
        return a is b
    return len(a) == len(b) and all(abs(x - y) <= tol for x, y in zip(a, b, strict=True))


def assert_same_run(got: dict[int, dict], ref: list[dict], tol: float = 1e-9) -> None:
    """Every step equals the reference: positions within ``tol``, same MST and Voronoi sets."""
    assert sorted(got) == [r["step"] for r in ref], "steps"
    for r in ref:
        g, k = got[r["step"]], r["step"]
        assert [a["id"] for a in g["agents"]] == [a["id"] for a in r["agents"]], f"step {k}"
        for a, e in zip(g["agents"], r["agents"], strict=True):
            for key in ("pos", "goal", "centroid", "command"):
                assert _close(a.get(key), e.get(key), tol), f"step {k} agent {a['id']} {key}"
            assert set(a["voronoi"]) == set(e["voronoi"]), f"step {k} agent {a['id']} voronoi"
            assert set(a["mst"]) == set(e["mst"]), f"step {k} agent {a['id']} mst"
            assert a["boundary"] == e["boundary"], f"step {k} agent {a['id']} boundary"
            for key in ("known_targets", "heard_targets"):  # network information model
                assert a.get(key) == e.get(key), f"step {k} agent {a['id']} {key}"
            assert _close(a.get("rect"), e.get("rect"), tol), f"step {k} agent {a['id']} rect"
            assert math.isclose(a.get("heading", 0.0), e.get("heading", 0.0), abs_tol=tol)
        assert g["mst_edges"] == r["mst_edges"], f"step {k} mst edges"
        assert _close(g["rect"], r["rect"], tol), f"step {k} rect"
        assert all(_close(x["pos"], y["pos"], tol) for x, y in
                   zip(g["targets"], r["targets"], strict=True)), f"step {k} targets"
