"""The supervisor of a distributed run: presence, the step barrier, the boundary service.

For each step k (ARCHITECTURE.md, "One step k"): ``StepPrepare(k)`` → every target's
``TargetPos(k)`` → Q(k) and the boundary agents (the supervisor plays the aerial team that sees
the whole formation) → ``StepStart(k)`` to all agents and ``Rect(k)`` to the boundary agents only
→ every agent's ``Done(k)`` → the step is written (``supervisor.recorder``).  Timeouts exist only
to detect faults; logical time is the step number.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

from common import messages as m
from common import topics
from common.centralized import agent_record, step_record, step_rect
from common.lloyd import Params
from common.scenario import Scenario
from supervisor.bus import Bus, Presence
from supervisor.recorder import Recorder


class RunAborted(RuntimeError):
    """The run cannot go on (a process is missing, died, or a step timed out)."""


@dataclass
class Timeouts:
    startup_s: float = 60.0
    step_s: float = 60.0


class Supervisor:
    def __init__(self, bus: Bus, sc: Scenario, params: Params, rec: Recorder, *,
                 timeouts: Timeouts | None = None, watchdog: Callable[[], None] | None = None):
        self.bus, self.sc, self.params, self.rec = bus, sc, params, rec
        self.run = bus.run_id
        self.timeouts = timeouts or Timeouts()
        self.watchdog = watchdog or (lambda: None)
        self.alive: dict[str, set[int]] = {"agent": set(), "target": set()}
        self.positions = {i: tuple(p) for i, p in enumerate(sc.agents.positions)}
        self.headings = {i: 0.0 for i in self.positions}
        self.prev_counters: dict[int, dict[str, int]] = {}
        self.prev_own: dict[str, int] = {}
        self.started = False

    def open(self) -> None:
        self.bus.subscribe(topics.target_pos_all(self.run))
        self.bus.subscribe(topics.done_all(self.run))
        self.bus.watch_alive()
        self.bus.declare_alive("supervisor", 0)

    # -- waiting ----------------------------------------------------------------------------
    def _next(self, deadline: float, what: Callable[[], str]):
        while True:
            self.watchdog()
            left = deadline - time.monotonic()
            if left <= 0:
                raise RunAborted(f"timed out waiting for {what()}")
            item = self.bus.get(timeout=min(left, 0.2))
            if item is None:
                continue
            msg = item[1]
            if isinstance(msg, Presence):
                self._presence(msg)
                continue
            return msg

    def _presence(self, p: Presence) -> None:
        if p.kind not in self.alive:
            return
        if p.alive:
            self.alive[p.kind].add(p.pid)
        elif p.pid in self.alive[p.kind]:
            self.alive[p.kind].discard(p.pid)
            if self.started:
                raise RunAborted(f"{p.kind} {p.pid} vanished (crashed or disconnected)")

    def wait_ready(self) -> float:
        """Wait until every agent and target process is present; returns the seconds waited."""
        t0 = time.monotonic()
        want = {"agent": set(range(self.sc.n_agents)), "target": set(range(self.sc.n_targets))}

        def missing() -> str:
            miss = {k: sorted(want[k] - self.alive[k]) for k in want}
            return "processes: " + ", ".join(f"{k} {v}" for k, v in miss.items() if v)

        deadline = t0 + self.timeouts.startup_s
        while any(want[k] - self.alive[k] for k in want):
            self.watchdog()
            item = self.bus.get(timeout=min(0.2, max(0.0, deadline - time.monotonic())))
            if item is not None and isinstance(item[1], Presence):
                self._presence(item[1])
            if time.monotonic() > deadline:
                raise RunAborted(f"timed out after {self.timeouts.startup_s} s waiting for "
                                 f"{missing()}")
        self.started = True
        return time.monotonic() - t0

    def _collect(self, kind: type, k: int, ids: set[int], id_of) -> dict[int, m.Message]:
        got: dict[int, m.Message] = {}
        deadline = time.monotonic() + self.timeouts.step_s
        while got.keys() != ids:
            msg = self._next(deadline, lambda: f"{kind.KIND}({k}) from {sorted(ids - got.keys())}")
            if isinstance(msg, kind) and msg.step == k and id_of(msg) in ids:
                got[id_of(msg)] = msg
        return got

    # -- one step ---------------------------------------------------------------------------
    def step(self, k: int) -> dict:
        t0 = time.perf_counter()
        run, live = self.run, tuple(sorted(self.positions))
        self.bus.publish(topics.ctl_prepare(run), m.StepPrepare(k))
        tpos = self._collect(m.TargetPos, k, set(range(self.sc.n_targets)), lambda x: x.target_id)
        targets = [tpos[t].pos for t in sorted(tpos)]
        rect, boundary = step_rect(self.params, self.positions, targets)
        self.bus.publish(topics.ctl_start(run), m.StepStart(k, tuple(boundary), live))
        for i in boundary:
            self.bus.publish(topics.inbox(run, "agent", i), m.Rect(k, rect))
        done = self._collect(m.Done, k, set(live), lambda x: x.agent_id)
        record = self._record(k, done, targets, rect)
        extra = self._message_counts(done, set(boundary))
        self.rec.step(record, extra, (time.perf_counter() - t0) * 1e3)
        return record

    def _record(self, k, done: dict[int, m.Done], targets, rect) -> dict:
        agents = []
        for i in sorted(done):
            d = done[i]
            agents.append(agent_record(i, d.pos, d.centroid, d.goal, d.cell, d.voronoi, d.mst,
                                       d.boundary, d.heading))
            self.positions[i] = d.goal if getattr(d, 'reached', None) is None else d.reached
            if d.heading is not None:
                self.headings[i] = d.heading
        return step_record(k, agents, targets, rect)

    def _message_counts(self, done: dict[int, m.Done], boundary: set[int]) -> dict:
        """Messages sent during this step, by kind (agents' counters + the supervisor's own)."""
        sent: dict[str, int] = {}
        rects_recv = rects_wrong = rejected = 0
        for i, d in done.items():
            prev = self.prev_counters.get(i, {})
            delta = {key: v - prev.get(key, 0) for key, v in d.counters.items()}
            self.prev_counters[i] = d.counters
            for key, v in delta.items():
                if key.startswith("sent.") and key != "sent.Done":
                    sent[key[5:]] = sent.get(key[5:], 0) + v
            rects_recv += delta.get("recv.Rect", 0)
            rects_wrong += 0 if i in boundary else delta.get("recv.Rect", 0)
            rejected += delta.get("rejected", 0)
        own = self.bus.counters()
        for key, v in own.items():
            if key.startswith("sent."):
                sent[key[5:]] = sent.get(key[5:], 0) + v - self.prev_own.get(key, 0)
        sent["TargetPos"] = sent.get("TargetPos", 0) + self.sc.n_targets
        sent["Done"] = len(done)
        rejected += own.get("rejected", 0) - self.prev_own.get("rejected", 0)
        self.prev_own = own
        row = {f"msgs_{kind}": v for kind, v in sent.items()}
        return {**row, "msgs_rejected": rejected, "rects_sent": len(boundary),
                "rects_received": rects_recv, "rects_to_non_boundary": rects_wrong}

    def stop(self, reason: str, step: int) -> None:
        self.bus.publish(topics.ctl_stop(self.run), m.Stop(max(0, step), reason[:200]))
