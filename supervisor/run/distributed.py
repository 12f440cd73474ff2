"""The supervisor of a distributed run: presence, the step barrier, the boundary service, crashes.

For each step k (docs/architecture.md, "One step k"), in round ``round_of(k, attempt)``:
``StepPrepare(k)`` to every live target → every ``TargetPos(k)`` → Q(k) and the boundary agents
(the supervisor plays the aerial team that sees the whole formation) → ``StepStart(k)`` to every
live agent and ``Rect(k)`` to the boundary agents only → every ``Done(k)`` → the step is written
(``supervisor.output.recorder``).  All traffic goes through the link layer (``runtime.transport``).

Crashes: a process whose liveliness token vanishes (killed: at once; hung: after the lease)
aborts the step.  Policy ``respawn`` asks the launcher to restart it — an agent from where it
stood when the step began — and redoes the step in a new round; policy ``drop`` goes on without
it (the summary records who was dropped and when).  Timeouts exist only to detect faults.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

from covtrack.common.centralized import agent_record, step_record, step_rect
from covtrack.common.control.lloyd import Params
from covtrack.common.protocol import messages as m
from covtrack.common.protocol.link import round_of
from covtrack.common.scenario.schema import Scenario
from covtrack.common.types import Addr
from covtrack.runtime.bus import Presence
from covtrack.runtime.transport import Delivery, Transport
from covtrack.supervisor.output.recorder import Recorder

_SENDER = {m.TargetPos: "target", m.Done: "agent"}


class RunAborted(RuntimeError):
    """The run cannot go on (a process is missing, died for good, or a step timed out)."""


class ProcessLost(RuntimeError):
    def __init__(self, who: Addr):
        super().__init__(f"{who[0]} {who[1]} vanished (crashed, hung or disconnected)")
        self.who = who


@dataclass
class Timeouts:
    startup_s: float = 60.0
    step_s: float = 60.0


@dataclass
class Hooks:
    """What the launcher lets the supervisor do to processes (absent in compose mode)."""

    watchdog: Callable[[], None] = lambda: None
    respawn: Callable[[Addr, tuple[float, float] | None, float], None] | None = None
    during_step: Callable[[int], None] = lambda k: None  # scheduled kills (fault injection)


@dataclass
class Events:
    lost: list[dict] = field(default_factory=list)
    dropped: list[dict] = field(default_factory=list)
    redone_steps: int = 0


class Supervisor:
    def __init__(self, tr: Transport, sc: Scenario, params: Params, rec: Recorder, *,
                 timeouts: Timeouts | None = None, hooks: Hooks | None = None,
                 positions=None, headings=None):
        self.tr, self.sc, self.params, self.rec = tr, sc, params, rec
        self.timeouts = timeouts or Timeouts()
        self.hooks = hooks or Hooks()
        self.policy = sc.faults.policy
        self.alive: dict[str, set[int]] = {"agent": set(), "target": set()}
        self.positions = dict(positions or {i: tuple(p) for i, p in
                                            enumerate(sc.agents.positions)})
        self.headings = dict(headings or {i: 0.0 for i in self.positions})
        self.targets = set(range(sc.n_targets))
        self.prev_counters: dict[int, dict[str, int]] = {}
        self.prev_own: dict[str, int] = {}
        self.events = Events()
        self.started = False
        self.prepared: set[int] = set()  # rounds whose StepPrepare went out
        self.first_attempt: dict[int, int] = {}  # steps whose first rounds must be skipped
        self.early: dict[int, list[Delivery]] = {}  # deliveries of a later round, kept
        self.unwritten: tuple | None = None  # the last completed step, written during the next

    # -- presence ---------------------------------------------------------------------------
    def _next(self, deadline: float, what: Callable[[], str]) -> Delivery:
        while True:
            self.hooks.watchdog()
            left = deadline - time.monotonic()
            if left <= 0:
                raise RunAborted(f"timed out waiting for {what()}")
            item = self.tr.get(timeout=min(left, 0.2))
            if isinstance(item, Presence):
                self._presence(item)
            elif item is not None:
                return item

    def _presence(self, p: Presence) -> None:
        if p.kind not in self.alive:
            return
        if p.alive:
            self.alive[p.kind].add(p.pid)
        elif p.pid in self.alive[p.kind]:
            self.alive[p.kind].discard(p.pid)
            in_run = p.pid in (self.positions if p.kind == "agent" else self.targets)
            if self.started and in_run:
                self.events.lost.append({"process": f"{p.kind}:{p.pid}", "time": time.time()})
                raise ProcessLost((p.kind, p.pid))

    def wait_ready(self) -> float:
        """Wait until every live agent and target process is present."""
        t0 = time.monotonic()
        want = {"agent": set(self.positions), "target": set(self.targets)}
        deadline = t0 + self.timeouts.startup_s
        while any(want[k] - self.alive[k] for k in want):
            self.hooks.watchdog()
            if time.monotonic() > deadline:
                miss = ", ".join(f"{k} {sorted(want[k] - self.alive[k])}" for k in want
                                 if want[k] - self.alive[k])
                raise RunAborted(f"timed out after {self.timeouts.startup_s} s waiting for "
                                 f"processes: {miss}")
            item = self.tr.get(timeout=0.2)
            if isinstance(item, Presence):
                self._presence(item)
        self.started = True
        return time.monotonic() - t0

    def _collect(self, kind: type, rnd: int, k: int, ids: set[int], id_of) -> dict:
        got: dict[int, m.Message] = {}
        for d in self.early.pop(rnd, []):
            self._take(d, kind, rnd, k, ids, id_of, got)
        deadline = time.monotonic() + self.timeouts.step_s
        while got.keys() != ids:
            d = self._next(deadline, lambda: f"{kind.KIND}({k}) from {sorted(ids - got.keys())}")
            if d.round > rnd:  # the next step's target positions, asked for in advance
                self.early.setdefault(d.round, []).append(d)
                continue
            self._take(d, kind, rnd, k, ids, id_of, got)
        return got

    @staticmethod
    def _take(d: Delivery, kind, rnd, k, ids, id_of, got: dict) -> None:
        msg = d.msg
        if (d.round == rnd and isinstance(msg, kind) and msg.step == k
                and id_of(msg) in ids and d.src == (_SENDER[kind], id_of(msg))):
            got[id_of(msg)] = msg

    # -- one step ---------------------------------------------------------------------------
    def step(self, k: int) -> dict:
        """Run step k to completion, redoing it after crashes; returns its record."""
        t0 = time.perf_counter()
        first = self.first_attempt.get(k, 0)
        for attempt in range(first, first + self.sc.faults.max_attempts):
            try:
                record = self._attempt(k, attempt, t0)
                self.events.redone_steps += attempt > first
                return record
            except ProcessLost as lost:
                for who in self._gather_lost(lost.who):
                    self._recover(who, k)
        raise RunAborted(f"step {k} failed {self.sc.faults.max_attempts} times")

    def _gather_lost(self, first: Addr, window_s: float = 0.5) -> list[Addr]:
        """Every process that vanishes within ``window_s`` of the first (one host going down
        takes all its processes): they are recovered together, in one new attempt."""
        lost = [first]
        deadline = time.monotonic() + window_s
        while (left := deadline - time.monotonic()) > 0:
            try:
                self._next(time.monotonic() + left, lambda: "")
            except ProcessLost as more:
                lost.append(more.who)
            except RunAborted:
                break
        return lost

    def _prepare(self, k: int, rnd: int, live: tuple[int, ...]) -> None:
        """Ask every live target for its position at step k (round ``rnd``)."""
        for t in sorted(self.targets):
            self.tr.send(rnd, ("target", t), m.StepPrepare(k, live))
        self.prepared.add(rnd)

    def _attempt(self, k: int, attempt: int, t0: float) -> dict:
        rnd = round_of(k, attempt)
        self.tr.advance(rnd)
        self.early = {r: ds for r, ds in self.early.items() if r >= rnd}
        live = tuple(sorted(self.positions))
        if rnd not in self.prepared:
            self._prepare(k, rnd, live)
        tpos = self._collect(m.TargetPos, rnd, k, set(self.targets), lambda x: x.target_id)
        targets = [tpos[t].pos for t in sorted(tpos)]
        rect, boundary = step_rect(self.params, self.positions, targets)
        start = m.StepStart(k, tuple(boundary), live, tuple(sorted(self.targets)))
        for i in live:
            self.tr.send(rnd, ("agent", i), start)
        for i in boundary:
            self.tr.send(rnd, ("agent", i), m.Rect(k, rect))
        nxt = round_of(k + 1, self.first_attempt.get(k + 1, 0))
        if k + 1 < self.sc.run.steps and nxt not in self.prepared:
            # o(k+1) does not depend on step k: ask for it now, off the critical path
            self._prepare(k + 1, nxt, live)
        self.hooks.during_step(k)
        self.flush()  # step k-1 is written while the agents work on step k
        done = self._collect(m.Done, rnd, k, set(live), lambda x: x.agent_id)
        t_end = time.perf_counter()
        record = self._record(k, done, targets, rect)
        self.unwritten = (record, self._message_counts(done, set(boundary)), t0, t_end)
        return record

    def flush(self) -> None:
        """Write the completed step not written yet (its metrics, the run directory, Rerun).

        Writing step k-1 once StepStart(k) is out keeps the metrics and the file and Rerun
        writes off the critical path; ``stop`` (the run's end, an abort, an interrupt) flushes
        it too.
        """
        if self.unwritten is not None:
            record, extra, t0, t_end = self.unwritten
            self.unwritten = None
            self.rec.step(record, extra, t0, t_end)

    def _recover(self, who: Addr, k: int) -> None:
        kind, pid = who
        self.tr.endpoint.forget_peer(who)  # a new process starts its streams from seq 0
        # Rounds that already carried messages to or from the lost process are never reused:
        # the others' streams with it would not start from seq 0.  The next step's round was
        # prepared in advance, so that step starts at a later attempt.
        self.prepared = {r for r in self.prepared if r < round_of(k, 0)}
        self.first_attempt[k + 1] = self.first_attempt.get(k + 1, 0) + 1
        self.early.clear()
        if self.policy == "respawn" and self.hooks.respawn is not None:
            start = self.positions.get(pid) if kind == "agent" else None
            self.hooks.respawn(who, start, self.headings.get(pid, 0.0))
            self.started = False
            self.wait_ready()
            if kind == "agent":
                self.prev_counters.pop(pid, None)
            return
        if self.policy == "respawn":
            raise RunAborted(f"{kind} {pid} was lost and this supervisor cannot respawn it")
        if kind == "agent":
            self.positions.pop(pid, None)
        else:
            self.targets.discard(pid)
        self.events.dropped.append({"process": f"{kind}:{pid}", "step": k})
        if kind == "agent" and not self.positions:
            raise RunAborted("every agent is lost")

    def _record(self, k, done: dict[int, m.Done], targets, rect) -> dict:
        agents = []
        for i in sorted(done):
            d = done[i]
            agents.append(agent_record(i, d.pos, d.centroid, d.goal, d.cell, d.voronoi, d.mst,
                                       d.boundary, d.heading, d.command))
            self.positions[i] = d.goal
            if d.heading is not None:
                self.headings[i] = d.heading
        return step_record(k, agents, targets, rect)

    def _message_counts(self, done: dict[int, m.Done], boundary: set[int]) -> dict:
        """Messages sent during this step by kind (agents' counters + the supervisor's own)."""
        sent: dict[str, int] = {}
        totals = {"rects_received": 0, "rects_to_non_boundary": 0, "msgs_rejected": 0,
                  "msgs_retransmitted": 0, "msgs_acks": 0, "msgs_lost": 0, "msgs_stale": 0}
        for i, d in done.items():
            prev = self.prev_counters.get(i, {})
            delta = {key: v - prev.get(key, 0) for key, v in d.counters.items()}
            self.prev_counters[i] = d.counters
            _tally(delta, sent, totals, exclude_done=True)
            totals["rects_received"] += delta.get("recv.Rect", 0)
            if i not in boundary:
                totals["rects_to_non_boundary"] += delta.get("recv.Rect", 0)
        own = self.tr.all_counters()
        _tally({key: v - self.prev_own.get(key, 0) for key, v in own.items()}, sent, totals,
               exclude_done=False)
        self.prev_own = own
        sent["TargetPos"] = len(self.targets) * (1 + (self.params.method == "importance")
                                                 * len(done))
        sent["Done"] = len(done)
        return {**{f"msgs_{kind}": v for kind, v in sent.items()}, **totals,
                "rects_sent": len(boundary)}

    def stop(self, reason: str, step: int) -> None:
        """End the run: write the last completed step, then tell every process to stop."""
        self.flush()
        rnd = round_of(step + 1, 0)
        for i in sorted(self.positions):
            self.tr.send(rnd, ("agent", i), m.Stop(max(0, step), reason[:200]))
        for t in sorted(self.targets):
            self.tr.send(rnd, ("target", t), m.Stop(max(0, step), reason[:200]))


def _tally(delta: dict, sent: dict, totals: dict, exclude_done: bool) -> None:
    for key, v in delta.items():
        if key.startswith("sent.") and not (exclude_done and key == "sent.Done"):
            sent[key[5:]] = sent.get(key[5:], 0) + v
    totals["msgs_rejected"] += (delta.get("rejected", 0) + delta.get("rejected.payload", 0)
                                + delta.get("rejected.kind", 0))
    totals["msgs_retransmitted"] += delta.get("link.retransmits", 0)
    totals["msgs_acks"] += delta.get("link.acks_sent", 0)
    totals["msgs_lost"] += delta.get("fault.lost", 0)
    totals["msgs_stale"] += delta.get("link.stale_round", 0) + delta.get("stale", 0)
