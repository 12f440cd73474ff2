"""The supervisor of a distributed run: a Zenoh shell around ``common.protocol.barrier.Barrier``.

The barrier decides everything about a step (which messages go out, what is awaited, when a step
is complete, what a crash means); this shell only delivers.  It takes each delivery and presence
change from the link layer (``runtime.transport``) to the barrier and carries out what comes
back: it sends, advances and forgets link-layer streams, asks the launcher to respawn a process,
turns the barrier's ``Wait`` into a wall-clock deadline (``on_timeout`` when it passes), runs the
fault-injection hook once StepStart(k) is out, and writes each completed step
(``supervisor.output.recorder``) — step k-1 while the agents work on step k, so the metrics, the
run directory and Rerun stay off the critical path — with its message counts.
The step protocol is described message by message in docs/architecture.md.

Liveness (docs/faults.md, "Pauses and the loss of the router or the supervisor"): what a loss
or a silence was is decided in ``liveness`` (an outage of this process's own connection, a
router crash, a lost process), and recorded in ``fault_record`` (``summary.json`` ``faults``,
one console line per event).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass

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
from covtrack.common.protocol.barrier import Barrier, Events, Phase, Timeouts
from covtrack.common.scenario.schema import Scenario
from covtrack.common.types import Addr
from covtrack.runtime.bus import Presence
from covtrack.runtime.transport import Delivery, Transport
from covtrack.supervisor.output.recorder import Recorder
from covtrack.supervisor.run.fault_record import FaultRecord
from covtrack.supervisor.run.liveness import (  # noqa: F401  (re-exported)
    STALL_S,
    Liveness,
    RouterCrashed,
    RunAborted,
    router_link,
)

# the transport's counters of what it dropped unused, by reason (``msgs_rejected_<reason>``):
# a MAC that does not verify, a key that names another link, undecodable or not a frame, a replay
REJECTED_BY = {"mac": ("rejected.mac",), "key": ("rejected.link",),
               "decode": ("rejected", "rejected.payload", "rejected.kind"),
               "stale": ("rejected.stale",)}
REJECTED = tuple(name for names in REJECTED_BY.values() for name in names)


@dataclass
class Hooks:
    """What the launcher lets the supervisor do to processes (absent in compose mode)."""

    watchdog: Callable[[], None] = lambda: None
    respawn: Callable[[Addr, tuple[float, float] | None, float], None] | None = None
    during_step: Callable[[int], None] = lambda k: None  # scheduled kills (fault injection)
    lost: Callable[[Addr, int], None] = lambda who, k: None  # a process lost during step k


class Supervisor(Liveness):
    def __init__(self, tr: Transport, sc: Scenario, params: Params, rec: Recorder, *,
                 timeouts: Timeouts | None = None, hooks: Hooks | None = None,
                 positions=None, headings=None, first_step: int = 0):
        self.tr, self.params, self.rec = tr, params, rec
        self.hooks = hooks or Hooks()
        self.bar = Barrier(sc, params, timeouts=timeouts, first_step=first_step,
                           can_respawn=self.hooks.respawn is not None,
                           positions=positions, headings=headings)
        self.events: Events = self.bar.events
        started = time.time() - (time.perf_counter() - getattr(rec, "t0", time.perf_counter()))
        self.faults = FaultRecord(self.events, started, sc.faults.lease_ms / 1e3)
        self.deadline: float | None = None  # time.monotonic() of the barrier's Wait
        self.link_up = router_link(tr)
        self.outage_since: float | None = None  # time.monotonic() the router connection went
        self._tick = time.monotonic()
        self.began = self.ended = False
        self.completed, self.record = first_step - 1, None
        self.t_step = time.perf_counter()  # when the step under way began
        self.unwritten: tuple | None = None  # the last completed step, written during the next
        self.prev_counters: dict[int, dict[str, int]] = {}
        self.prev_own: dict[str, int] = {}
        self.reported = 0  # events.lost told to hooks.lost
        self._do = {Send: self._send, Advance: lambda a: self.tr.advance(a.round),
                    Forget: lambda a: self.tr.endpoint.forget_peer(a.who),
                    Wait: self._wait, Respawn: self._respawn, Started: self._started,
                    Completed: self._completed, End: self._end}

    # -- delivering -------------------------------------------------------------------------
    def wait_ready(self) -> float:
        """Wait until every live agent and target process is present; returns the seconds."""
        t0 = time.monotonic()
        if not self.began:
            self.began = True
            self._apply(self.bar.start())
        self._pump(lambda: self.bar.running)
        self.t_step = time.perf_counter()
        return time.monotonic() - t0

    def step(self, k: int) -> dict:
        """Deliver until step k is complete (redone after crashes); returns its record."""
        if not self.bar.running:
            self.wait_ready()
        self._pump(lambda: self.completed >= k)
        return self.record

    def _pump(self, done: Callable[[], bool]) -> None:
        while not done():
            if self.ended:
                raise RunAborted(f"the run has ended ({self.bar.status()})")
            self._watch()
            now = self._clock()
            if self.bar.phase is Phase.GATHERING and self.outage_since is None \
                    and not self.link_up():
                self.faults.link_down(now)
            if self.deadline is not None and now >= self.deadline:
                self.deadline = None
                self._apply(self._deadline_passed(now))
                continue
            left = 0.2 if self.deadline is None else min(0.2, self.deadline - now)
            item = self.tr.get(timeout=left)
            if item is not None:
                self._apply(self._feed(item))

    def _feed(self, item: Delivery | Presence) -> list[Action]:
        if isinstance(item, Presence):
            who = (item.kind, item.pid)
            if item.alive:
                return self.bar.on_alive(who)
            if self.bar.running:
                self._event("WARN", f"{who[0]}:{who[1]} lost (its liveliness token vanished)")
            was = self.bar.phase
            out = self.bar.on_lost(who, time.time())
            if was is not Phase.GATHERING and self.bar.phase is Phase.GATHERING:
                self.faults.gathering(time.monotonic())
            return out
        return self.bar.handle(item.src, item.round, item.msg)

    def _event(self, level: str, text: str) -> None:
        """A text event on the recording's step timeline, at the step under way."""
        self.rec.sink.log_event(self.completed + 1, level, text, kind="faults")

    def _apply(self, actions: list[Action]) -> None:
        for a in actions:
            self._do[type(a)](a)

    # -- the barrier's actions --------------------------------------------------------------
    def _send(self, a: Send) -> None:
        msg = a.msg
        if isinstance(msg, m.StepStart) and a.dst[0] == "agent":  # the world's pose of it
            i = a.dst[1]
            msg = dataclasses.replace(msg, pose=(*self.bar.positions[i],
                                                 self.bar.headings.get(i, 0.0)))
        self.tr.send(a.round, a.dst, msg)

    def _wait(self, a: Wait) -> None:
        self.deadline = time.monotonic() + a.seconds

    def _respawn(self, a: Respawn) -> None:
        if a.who[0] == "agent":
            self.prev_counters.pop(a.who[1], None)  # the new process counts from zero
        where = "" if a.start is None else f" at ({a.start[0]:.3f}, {a.start[1]:.3f})"
        self._watch()  # never respawn against a dead router
        self._event("INFO", f"{a.who[0]}:{a.who[1]} respawned{where}; the step is redone")
        self.faults.respawned(a.who, self.bar.step, where)
        self.hooks.respawn(a.who, a.start, a.heading)

    def _started(self, a: Started) -> None:
        self.hooks.during_step(a.step)
        self.flush()  # step k-1 is written while the agents work on step k

    def _completed(self, a: Completed) -> None:
        t_end = time.perf_counter()
        counts = self._message_counts(a.done, set(a.boundary))
        self.unwritten = (a.record, counts, self.t_step, t_end)
        self.t_step, self.completed, self.record = t_end, a.step, a.record

    def _end(self, a: End) -> None:
        self.ended = True
        if a.error is not None:
            self._event("ERROR", f"run aborted: {a.error}")
            raise RunAborted(a.error)

    # -- writing ----------------------------------------------------------------------------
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

    def _message_counts(self, done: dict[int, m.Done], boundary: set[int]) -> dict:
        """Messages sent during this step by kind (agents' counters + the supervisor's own)."""
        sent: dict[str, int] = {}
        heard = 0  # TargetPos the agents received (network information model)
        totals = {"rects_received": 0, "rects_to_non_boundary": 0, "msgs_rejected": 0,
                  "msgs_retransmitted": 0, "msgs_acks": 0, "msgs_lost": 0, "msgs_stale": 0,
                  **{f"msgs_rejected_{reason}": 0 for reason in REJECTED_BY}}
        for i, d in done.items():
            prev = self.prev_counters.get(i, {})
            delta = {key: v - prev.get(key, 0) for key, v in d.counters.items()}
            self.prev_counters[i] = d.counters
            _tally(delta, sent, totals, exclude_done=True)
            totals["rects_received"] += delta.get("recv.Rect", 0)
            heard += delta.get("recv.TargetPos", 0)
            if i not in boundary:
                totals["rects_to_non_boundary"] += delta.get("recv.Rect", 0)
        own = self.tr.all_counters()
        _tally({key: v - self.prev_own.get(key, 0) for key, v in own.items()}, sent, totals,
               exclude_done=False)
        self.prev_own = own
        if uses_network(self.params):  # to the supervisor, and to the agents within r
            sent["TargetPos"] = len(self.bar.targets) + heard
        else:
            sent["TargetPos"] = len(self.bar.targets) * (
                1 + (self.params.method == "importance") * len(done))
        sent["Done"] = len(done)
        return {**{f"msgs_{kind}": v for kind, v in sent.items()}, **totals,
                "rects_sent": len(boundary)}

    def stop(self, reason: str, step: int) -> None:
        """End the run: write the last completed step, then tell every process to stop
        (unless the router is gone: nobody would hear it, and each send would wait for a
        subscriber; the processes stop by themselves, or the launcher stops them)."""
        self.flush()
        actions = self.bar.stop(reason, step)
        if self.link_up():
            self._apply(actions)


def _tally(delta: dict, sent: dict, totals: dict, exclude_done: bool) -> None:
    for key, v in delta.items():
        if key.startswith("sent.") and not (exclude_done and key == "sent.Done"):
            sent[key[5:]] = sent.get(key[5:], 0) + v
    totals["msgs_rejected"] += sum(delta.get(k, 0) for k in REJECTED)
    for reason, names in REJECTED_BY.items():
        totals[f"msgs_rejected_{reason}"] += sum(delta.get(k, 0) for k in names)
    totals["msgs_retransmitted"] += delta.get("link.retransmits", 0)
    totals["msgs_acks"] += delta.get("link.acks_sent", 0)
    totals["msgs_lost"] += delta.get("fault.lost", 0)
    totals["msgs_stale"] += delta.get("link.stale_round", 0) + delta.get("stale", 0)
