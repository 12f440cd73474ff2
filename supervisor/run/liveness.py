"""The supervisor's liveness decisions (docs/faults.md, "Pauses and the loss of the router or
the supervisor"; the record they leave: ``fault_record``), a part of ``Supervisor``.

A deadline counts only time this process was watching: a stall of its own (SIGSTOP, a long
write) longer than ``STALL_S`` moves it on by as much.  Losses gathered with the loss of this
process's own connection to the router are an outage: waited for up to ``OUTAGE_S``, nobody
blamed or respawned, the step redone (``Barrier.on_outage_over``).  A router whose exit the
launcher saw (``RouterCrashed`` from ``Hooks.watchdog``) ends the run at once, and the losses
seen with it are the router's.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from covtrack.common.protocol.actions import Action, End
from covtrack.common.protocol.barrier import Phase
from covtrack.runtime.lifetime import OUTAGE_S

STALL_S = 1.0  # a gap this long between two looks at the clock: this process was not running


class RunAborted(RuntimeError):
    """The run cannot go on (a process is missing, died for good, or a step timed out)."""


class RouterCrashed(RunAborted):
    """The launcher saw the run's router exit (``Hooks.watchdog``)."""


class Liveness:
    """The methods of ``Supervisor`` that decide what a loss or a silence was."""

    def _clock(self) -> float:
        """time.monotonic(); a stall of this process moves the deadline on by its length."""
        now = time.monotonic()
        if now - self._tick > STALL_S:
            self.faults.stalled(self._tick, now)
            if self.deadline is not None:
                self.deadline += now - self._tick
        self._tick = now
        return now

    def _deadline_passed(self, now: float) -> list[Action]:
        """The barrier's Wait is over; unless the losses it gathered came with the loss of the
        connection to the router (an outage, also when the connection is back already:
        ``FaultRecord.own_link_dropped``): then that is waited for, up to OUTAGE_S."""
        if self.outage_since is None:
            if self.bar.phase is not Phase.GATHERING or (
                    self.link_up() and not self.faults.own_link_dropped(self._all_gone())):
                return self._report_losses(self.bar.on_timeout(time.time()))
            self.outage_since = self.faults.outage_began(self.bar.step, now, self._gathered())
            self._event("WARN", "lost the connection to the router; waiting for it")
        if self.link_up():
            out = self.bar.on_outage_over()
            took = self.faults.outage_over(now, redone=True)
            self._event("INFO", f"the router is back after {took:.1f} s; the step is redone")
            self.outage_since = None
            return out
        if now - self.outage_since >= OUTAGE_S:
            self.bar.forgive_gathered()  # the router was lost, not each process
            self.faults.outage_over(now, redone=False)
            raise RunAborted(f"lost the router: no connection to it for {OUTAGE_S:g} s")
        self.deadline = now + 0.1
        return []

    def _report_losses(self, out: list[Action]) -> list[Action]:
        """Tell the hook of each process the barrier now counts lost (once a gathering is over,
        so that the losses of an outage, forgiven, are never told); returns ``out``."""
        for e in self.events.lost[self.reported:]:
            kind, pid = e["process"].split(":")
            self.hooks.lost((kind, int(pid)), self.completed + 1)
        self.reported = len(self.events.lost)
        ends = any(isinstance(a, End) for a in out)  # its error line says it all: no more lines
        self.faults.report(self.bar.step, quiet=ends)
        return out

    def _gathered(self) -> int:
        """How many processes the gathering under way saw vanish."""
        return len(self.events.lost) - self.bar.gather_mark

    def _all_gone(self) -> bool:
        """Whether every process of the run vanished in the gathering under way."""
        gone = {e["process"] for e in self.events.lost[self.bar.gather_mark:]}
        return len(gone) >= len(self.bar.positions) + len(self.bar.targets)

    def _watch(self) -> None:
        """``hooks.watchdog``; a router crash forgives the losses seen with it."""
        try:
            self.hooks.watchdog()
        except RouterCrashed as exc:
            gone = self._gathered() if self.bar.phase is Phase.GATHERING else 0
            if gone:
                self.bar.forgive_gathered()
            self.faults.router_crashed(self.bar.step, str(exc), gone)
            raise


def router_link(tr) -> Callable[[], bool]:
    """Whether ``tr``'s session (a Zenoh client) is connected to its router now."""
    session = getattr(getattr(tr, "bus", None), "session", None)
    if session is None:
        return lambda: True
    return lambda: bool(session.info.routers_zid())


