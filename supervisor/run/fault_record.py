"""The fault record of a distributed run: ``summary.json`` ``faults`` and one console line per
event (docs/faults.md, "The fault record"; keys: docs/outputs.md).

``faults.lost`` holds only processes that were lost: the losses a gathering ends with, each with
the step it cut and the seconds since the run started beside its Unix time.  Losses that came
with the loss of the supervisor's own connection to the router are an **outage** of that
connection, listed under ``faults.outages`` (when, how long, the step redone, how many processes
were seen gone with it), and nobody is listed lost.  The connection counts as lost when the
shell saw it down during the gathering, or when this process stalled for at least the Zenoh
lease (SIGSTOP, a stalled VM) and every process of the run vanished in the gathering: the
router has then dropped its session, and every token it saw went with it, even if the session
is back by the time the gathering ends.  (A stall of the Python thread alone, with Zenoh's own
threads running, drops no session: then some process's loss is its own.)  A router
crash (``RouterCrashed``) is the router's: the losses seen with it are forgiven and it is one
outage entry whose cause is ``router crashed``.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from covtrack.common.protocol.barrier_state import Events

GAP_SLACK_S = 1.0  # a stall this much before a gathering began still explains its losses


class FaultRecord:
    def __init__(self, events: Events, started: float, lease_s: float):
        """``started``: the run's start as a Unix time; ``lease_s``: the Zenoh lease."""
        self.events, self.started, self.lease_s = events, started, lease_s
        self.console: Callable[[str], None] = lambda text: None  # Progress.note
        self.told_lost = self.told_dropped = 0
        self.stall: tuple[float, float] | None = None  # monotonic: this process did not run
        self.down: tuple[float, float] | None = None  # monotonic: its session had no router
        self.gather_t: float | None = None  # monotonic: when the gathering under way began
        self.outage: dict | None = None  # the outage under way (also in events.outages)
        self.outage_t = 0.0  # monotonic: when it began

    def since(self, at: float) -> float:
        """Seconds since the run started, for the Unix time ``at``."""
        return round(at - self.started, 3)

    # -- evidence that this process's own connection went ---------------------------------
    def stalled(self, since: float, now: float) -> None:
        """This process did not run from ``since`` to ``now`` (monotonic)."""
        if now - since >= self.lease_s:  # the router may have dropped this session meanwhile
            self.stall = (since, now)

    def link_down(self, now: float) -> None:
        """The session was seen without its router at ``now`` (monotonic)."""
        self.down = (now if self.down is None else self.down[0], now)

    def gathering(self, now: float) -> None:
        self.gather_t = now

    def _recent(self, gap: tuple[float, float] | None) -> bool:
        return (gap is not None and self.gather_t is not None
                and gap[1] >= self.gather_t - self.lease_s - GAP_SLACK_S)

    def own_link_dropped(self, all_gone: bool) -> bool:
        """Whether the gathering under way (``all_gone``: every process of the run vanished
        in it) came with a loss of this process's connection."""
        return self._recent(self.down) or (all_gone and self._recent(self.stall))

    # -- events ----------------------------------------------------------------------------
    def report(self, step: int, quiet: bool = False) -> None:
        """Losses and drops the barrier recorded since the last call: their step and time since
        the start added, one console line each (none if ``quiet``: the run ends with them, and
        its error line says why)."""
        say = (lambda text: None) if quiet else self.console
        for e in self.events.lost[self.told_lost:]:
            e.setdefault("step", step)
            e["since_start_s"] = self.since(e["time"])
            say(f"covtrack: step {e['step']}: {e['process']} lost")
        for e in self.events.dropped[self.told_dropped:]:
            e["since_start_s"] = self.since(time.time())
            say(f"covtrack: step {e['step']}: {e['process']} dropped (policy drop); "
                         "the run goes on without it")
        self.told_lost, self.told_dropped = len(self.events.lost), len(self.events.dropped)
        self.stall = self.down = self.gather_t = None

    def forgiven(self) -> None:
        """The barrier deleted the gathering's losses (an outage's): nothing more to tell."""
        self.told_lost = min(self.told_lost, len(self.events.lost))
        self.gather_t = None

    def respawned(self, who: tuple[str, int], step: int, where: str) -> None:
        now = time.time()
        self.events.respawned.append({"process": f"{who[0]}:{who[1]}", "step": step,
                                      "time": now, "since_start_s": self.since(now)})
        self.console(f"covtrack: step {step}: {who[0]}:{who[1]} respawned{where}; the step is "
                     "redone")

    def outage_began(self, step: int, now: float, seen_gone: int) -> float:
        """An outage of the router connection cut ``step``; returns its monotonic start."""
        gaps = [g for g in (self.stall, self.down) if self._recent(g)]
        begun = min([now, *(g[0] for g in gaps)])
        at = time.time() - (now - begun)
        cause = "supervisor stalled" if self._recent(self.stall) else "connection lost"
        self.outage = {"cause": cause, "step": step, "time": at, "since_start_s": self.since(at),
                       "duration_s": None, "seen_gone": seen_gone, "redone_step": None}
        self.events.outages.append(self.outage)
        self.outage_t, self.stall, self.down = begun, None, None
        self.console(f"covtrack: step {step}: lost the connection to the router ({cause}); "
                     "waiting for it")
        return begun

    def outage_over(self, now: float, redone: bool) -> float:
        """The outage under way ended (``redone``: the connection is back and the step is
        redone; else the run ends); returns its length in seconds."""
        took = now - self.outage_t
        if self.outage is not None:
            self.outage |= {"duration_s": round(took, 3),
                            "redone_step": self.outage["step"] if redone else None}
            if redone:
                self.console(f"covtrack: step {self.outage['step']}: the router is back after "
                             f"{took:.1f} s; nobody lost, the step is redone")
        self.outage = None
        self.forgiven()
        return took

    def router_crashed(self, step: int, error: str, seen_gone: int) -> None:
        """The launcher saw the router exit: the run ends; the processes seen gone went with
        it and are not lost."""
        now = time.time()
        self.events.outages.append({"cause": "router crashed", "step": step, "time": now,
                                    "since_start_s": self.since(now), "duration_s": None,
                                    "seen_gone": seen_gone, "redone_step": None,
                                    "error": error})
        self.forgiven()
