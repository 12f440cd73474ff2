"""The supervisor's step barrier, as a pure state machine (no clock, no I/O).

The shell (``supervisor.run.distributed``) delivers what happens and carries out what comes
back: ``handle(src, round, msg)`` for a message, ``on_alive`` / ``on_lost`` for a liveliness
token that appears / vanishes, ``on_timeout`` when the deadline of the last ``Wait`` passed,
``start()`` once, ``stop()`` at the end.  Each returns a list of ``common.protocol.actions``.

One step k, attempt a, in round ``round_of(k, a)`` (phases ``Phase``): TARGETS —
``StepPrepare(k, live)`` to the live targets (``live`` empty in the network information model),
every ``TargetPos(k)`` awaited, then Q(k) and the boundary agents (``centralized.step_rect``;
the supervisor plays the aerial team that sees the whole formation); DONES — ``StepStart(k)``
to every live agent with the agents the radio medium links it with (``common.protocol.medium``),
``Rect(k)`` to the boundary agents only, ``StepPrepare(k+1)`` asked for now, every ``Done(k)``
awaited.  A lost process aborts the attempt; losses within ``gather_s`` are recovered together
(GATHERING), in a round never reused; ``respawn`` waits for the process back (WAITING), ``drop``
goes on without it; losses that were the shell's own outage (its router connection gone) are
forgiven (``on_outage_over``).
Message by message: docs/architecture.md.
"""

from __future__ import annotations

from collections import Counter

from covtrack.common.centralized import RECORD_FIELDS, agent_record, step_record
from covtrack.common.control.knowledge import record_rect
from covtrack.common.control.lloyd import Params, uses_network
from covtrack.common.protocol import messages as m
from covtrack.common.protocol.actions import (
    Action,
    Advance,
    Completed,
    End,
    Forget,
    Respawn,
    Send,
    Started,
    Wait,
)
from covtrack.common.protocol.barrier_state import Events, Phase, Timeouts
from covtrack.common.protocol.dissemination import start_messages
from covtrack.common.protocol.link import round_of
from covtrack.common.scenario.schema import Scenario
from covtrack.common.types import Addr, Point

__all__ = ["Barrier", "Events", "Phase", "Timeouts"]


class Barrier:
    """The supervisor's side of the step protocol, from ``first_step`` to the last step."""

    def __init__(self, sc: Scenario, params: Params, *, timeouts: Timeouts | None = None,
                 can_respawn: bool = False, first_step: int = 0, positions=None, headings=None):
        self.params, self.steps = params, sc.run.steps
        self.policy, self.max_attempts = sc.faults.policy, sc.faults.max_attempts
        self.timeouts, self.can_respawn = timeouts or Timeouts(), can_respawn
        self.positions: dict[int, Point] = dict(
            positions or {i: tuple(p) for i, p in enumerate(sc.agents.positions)})
        self.headings: dict[int, float] = dict(headings or {i: 0.0 for i in self.positions})
        self.targets: set[int] = set(range(sc.n_targets))
        self.alive: dict[str, set[int]] = {"agent": set(), "target": set()}
        self.events, self.counters = Events(), Counter()
        self.phase, self.running = Phase.WAITING, False  # running: everyone was there once
        self.step, self.attempt, self.first, self.pending, self.round = first_step, 0, 0, 0, -1
        self.prepared: set[int] = set()  # rounds whose StepPrepare went out
        self.first_attempt: dict[int, int] = {}  # steps whose first attempts must be skipped
        self.early: dict[int, list[tuple[Addr, m.Message]]] = {}  # of a prepared later round
        self.got: dict[int, m.Message] = {}  # TargetPos or Done of the current phase, by id
        self.lost: list[Addr] = []
        self.gather_mark = 0  # len(events.lost) when the gathering under way began
        self.tpos: dict[int, Point] = {}
        self.rect, self.boundary = None, ()

    # -- events -----------------------------------------------------------------------------
    def start(self) -> list[Action]:
        """The run begins: wait for every process, then begin the first step."""
        return [Wait(self.timeouts.startup_s), *self._if_ready()]

    def on_alive(self, who: Addr) -> list[Action]:
        if who[0] not in self.alive:
            return []
        self.alive[who[0]].add(who[1])
        return self._if_ready()

    def on_lost(self, who: Addr, at: float) -> list[Action]:
        """``who``'s liveliness token vanished (killed, hung or cut off); ``at``: wall time."""
        kind, pid = who
        if pid not in self.alive.get(kind, ()):
            return []
        self.alive[kind].discard(pid)
        if not self.running or not self._in_run(who) or self.phase is Phase.ENDED:
            return []
        self.events.lost.append({"process": f"{kind}:{pid}", "time": at})
        return self._lose([who])

    def on_timeout(self, at: float) -> list[Action]:
        """The deadline of the last ``Wait`` passed."""
        if self.phase is Phase.WAITING:
            miss = ", ".join(f"{kind} {ids}" for kind, ids in self._missing().items() if ids)
            return self._end(f"timed out after {self.timeouts.startup_s} s waiting for "
                             f"processes: {miss}")
        if self.phase is Phase.GATHERING:
            return self._recover()
        if self.phase in (Phase.TARGETS, Phase.DONES):
            return self._silent(at)
        return []

    def handle(self, src: Addr, rnd: int, msg: m.Message) -> list[Action]:
        if self.phase not in (Phase.TARGETS, Phase.DONES):
            self.counters["ignored"] += 1
            return []
        if rnd > self.round and rnd in self.prepared:  # o(k+1), asked for in advance
            self.early.setdefault(rnd, []).append((src, msg))
            return []
        if rnd != self.round or not self._take(src, msg):
            self.counters["stale" if rnd != self.round else "unexpected"] += 1
            return []
        return self._progress()

    def stop(self, reason: str, step: int) -> list[Action]:
        """Tell every live process the run ends after ``step`` (``reason`` is logged); one
        whose token is gone is not waited for (each send to it would wait for a subscriber)."""
        self.phase = Phase.ENDED
        rnd, msg = round_of(step + 1, 0), m.Stop(max(0, step), reason[:200])
        agents, targets = self.alive["agent"], self.alive["target"]
        return ([Send(("agent", i), msg, rnd) for i in sorted(self.positions) if i in agents]
                + [Send(("target", t), msg, rnd) for t in sorted(self.targets) if t in targets])

    def status(self) -> str:
        """One line: what the barrier waits for (for logs and error messages)."""
        return f"step {self.step} attempt {self.attempt} (round {self.round}): {self.phase.value}"

    # -- presence ---------------------------------------------------------------------------
    def _in_run(self, who: Addr) -> bool:
        return who[1] in (self.positions if who[0] == "agent" else self.targets)

    def _missing(self) -> dict[str, list[int]]:
        want = {"agent": set(self.positions), "target": self.targets}
        return {kind: sorted(want[kind] - self.alive[kind]) for kind in want}

    def _if_ready(self) -> list[Action]:
        if self.phase is not Phase.WAITING or any(self._missing().values()):
            return []
        self.running = True
        return self._begin(self.step, self.pending)

    # -- one step ---------------------------------------------------------------------------
    def _begin_step(self, k: int) -> list[Action]:
        self.step, self.first = k, self.first_attempt.get(k, 0)
        return self._begin(k, self.first)

    def _begin(self, k: int, attempt: int) -> list[Action]:
        rnd = round_of(k, attempt)
        self.attempt, self.round, self.phase, self.got = attempt, rnd, Phase.TARGETS, {}
        self.early = {r: ds for r, ds in self.early.items() if r >= rnd}
        out: list[Action] = [Advance(rnd)]
        if rnd not in self.prepared:
            out += self._prepare(k, rnd)
        out.append(Wait(self.timeouts.step_s))
        for src, msg in self.early.pop(rnd, []):
            self._take(src, msg)
        return out + self._progress()

    def _prepare(self, k: int, rnd: int) -> list[Action]:
        """Ask every live target for its position at step k (round ``rnd``)."""
        self.prepared.add(rnd)
        live = () if uses_network(self.params) else tuple(sorted(self.positions))
        ask = m.StepPrepare(k, live)  # network model: the targets reply to the supervisor only
        return [Send(("target", t), ask, rnd) for t in sorted(self.targets)]

    def _take(self, src: Addr, msg: m.Message) -> bool:
        """Keep a TargetPos(k) (phase TARGETS) or Done(k) (DONES) from whom it names."""
        if self.phase is Phase.TARGETS:
            kind, ids, pid = m.TargetPos, self.targets, getattr(msg, "target_id", None)
        else:
            kind, ids, pid = m.Done, self.positions, getattr(msg, "agent_id", None)
        if not isinstance(msg, kind) or msg.step != self.step or pid not in ids:
            return False
        if src != (("target" if kind is m.TargetPos else "agent"), pid) or pid in self.got:
            return False
        self.got[pid] = msg
        return True

    def _progress(self) -> list[Action]:
        if self.phase is Phase.TARGETS and self.got.keys() == self.targets:
            return self._start_agents()
        if self.phase is Phase.DONES and self.got.keys() == self.positions.keys():
            return self._complete()
        return []

    def _start_agents(self) -> list[Action]:
        k, rnd = self.step, self.round
        self.tpos = {t: self.got[t].pos for t in sorted(self.got)}
        self.rect, self.boundary, sends = start_messages(self.params, self.positions, self.tpos,
                                                         k)
        out: list[Action] = [Send(to, msg, rnd) for to, msg in sends]
        nxt = round_of(k + 1, self.first_attempt.get(k + 1, 0))
        if k + 1 < self.steps and nxt not in self.prepared:
            out += self._prepare(k + 1, nxt)
        self.phase, self.got = Phase.DONES, {}
        return out + [Started(k, self.attempt), Wait(self.timeouts.step_s)]

    def _complete(self) -> list[Action]:
        k, done = self.step, self.got
        agents = []
        for i, d in sorted(done.items()):
            agents.append(agent_record(i, d.pos, d.centroid, d.goal,
                                       **{k: getattr(d, k) for k in RECORD_FIELDS}))
            self.positions[i] = d.goal
            if d.heading is not None:
                self.headings[i] = d.heading
        if uses_network(self.params):
            self.rect = record_rect({i: done[i].rect for i in done})
        record = step_record(k, agents, self.tpos, self.rect)
        self.events.redone_steps += self.attempt > self.first
        out: list[Action] = [Completed(k, record, dict(done), self.boundary)]
        if k + 1 >= self.steps:
            return out + self._end(None)
        return out + self._begin_step(k + 1)

    def _end(self, error: str | None) -> list[Action]:
        self.phase = Phase.ENDED
        return [End(error)]

    # -- crashes ----------------------------------------------------------------------------
    def _lose(self, whos: list[Addr]) -> list[Action]:
        if self.phase is Phase.GATHERING:
            self.lost += whos
            return []
        self.lost, self.phase = list(whos), Phase.GATHERING
        self.gather_mark = len(self.events.lost) - len(whos)  # the events of this gathering
        return [Wait(self.timeouts.gather_s)]

    def on_outage_over(self) -> list[Action]:
        """The shell's connection to the router is back after an outage: the losses gathered
        meanwhile were the outage's (every token vanished with the connection), so nobody is
        blamed or respawned; the step under way is redone at the next attempt once every
        process is present again (their sessions reconnect by themselves)."""
        if self.phase is not Phase.GATHERING:
            return []
        self.forgive_gathered()
        return self._recover()

    def forgive_gathered(self) -> None:
        """The losses of the gathering under way were an outage's: no process is told lost."""
        del self.events.lost[self.gather_mark:]
        self.lost = []

    def _silent(self, at: float) -> list[Action]:
        """The deadline passed with TargetPos or Done missing: their senders count as lost."""
        kind = "target" if self.phase is Phase.TARGETS else "agent"
        missing = sorted((self.targets if kind == "target" else self.positions.keys())
                         - self.got.keys())
        if self.policy == "respawn" and not self.can_respawn:
            what = "TargetPos" if kind == "target" else "Done"
            return self._end(f"timed out waiting for {what}({self.step}) from {missing}")
        for pid in missing:
            self.alive[kind].discard(pid)
            self.events.lost.append({"process": f"{kind}:{pid}", "time": at})
        self.lost = [(kind, pid) for pid in missing]
        return self._recover()

    def _recover(self) -> list[Action]:
        """Recover every gathered loss together; the step is redone at the next attempt.
        A process whose token is back by now (its session reconnected) is not replaced."""
        k = self.step
        lost = [w for w in self.lost if w[1] not in self.alive.get(w[0], ())]
        out: list[Action] = [Forget(who) for who in lost]
        # rounds that carried messages to or from a lost process are never reused; the next
        # step's round may have been prepared already, so that step starts one attempt later
        self.prepared = {r for r in self.prepared if r < round_of(k, 0)}
        self.first_attempt[k + 1] = self.first_attempt.get(k + 1, 0) + 1
        self.early.clear()
        self.lost, self.pending = [], self.attempt + 1
        if self.pending >= self.first + self.max_attempts:
            return out + self._end(f"step {k} failed {self.max_attempts} times")
        if self.policy == "respawn":
            if lost and not self.can_respawn:
                kind, pid = lost[0]
                return out + self._end(f"{kind} {pid} was lost and this supervisor cannot "
                                       "respawn it")
            out += [Respawn(w, self.positions.get(w[1]) if w[0] == "agent" else None,
                            self.headings.get(w[1], 0.0) if w[0] == "agent" else 0.0)
                    for w in lost]
        else:
            self._drop(lost)
            if not self.positions:
                return out + self._end("every agent is lost")
        self.phase = Phase.WAITING
        return out + [Wait(self.timeouts.startup_s), *self._if_ready()]

    def _drop(self, lost: list[Addr]) -> None:
        for kind, pid in lost:
            if kind == "agent":
                self.positions.pop(pid, None)
            else:
                self.targets.discard(pid)
            self.events.dropped.append({"process": f"{kind}:{pid}", "step": self.step})
