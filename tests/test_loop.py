"""`runtime.loop.serve`: a robot watches only the supervisor's liveliness token (not the other
N + M robots', a start-up storm of (N + M)^2 notifications), so it learns that a process was
lost, and maybe replaced, from the supervisor redoing a step: the first message of a redone
round from the supervisor makes every key's match be asked again, once per round."""

from __future__ import annotations

from covtrack.common.protocol import messages as m
from covtrack.common.protocol.link import round_of
from covtrack.common.types import SUPERVISOR
from covtrack.runtime.loop import serve
from covtrack.runtime.transport import Delivery


class FakeBus:
    def __init__(self) -> None:
        self.rematched = 0

    def rematch(self) -> None:
        self.rematched += 1


class FakeTransport:
    """Hands out ``items`` in order, then Stop; counts the Bus's rematches at each delivery."""

    def __init__(self, items: list[Delivery]) -> None:
        self.bus, self.items = FakeBus(), [*items, Delivery(0, SUPERVISOR, m.Stop(0, "end"))]

    def get(self, timeout: float):
        return self.items.pop(0) if self.items else None


def _rematches_seen(items: list[Delivery]) -> list[int]:
    tr = FakeTransport(items)
    seen: list[int] = []
    assert serve(tr, lambda d: seen.append(tr.bus.rematched), poll_s=0.01) == "stop"
    return seen


def test_a_redone_round_from_the_supervisor_rematches_once_before_it_is_handled():
    redo = round_of(4, 1)
    items = [Delivery(round_of(3, 0), SUPERVISOR, m.StepPrepare(3)),
             Delivery(round_of(4, 0), SUPERVISOR, m.StepPrepare(4)),
             Delivery(redo, SUPERVISOR, m.StepPrepare(4)),  # step 4 redone: attempt 1
             Delivery(redo, SUPERVISOR, m.StepPrepare(4)),  # the same round again: no more
             Delivery(round_of(5, 0), SUPERVISOR, m.StepPrepare(5)),
             Delivery(round_of(5, 2), SUPERVISOR, m.StepPrepare(5))]  # redone twice more
    assert _rematches_seen(items) == [0, 0, 1, 1, 1, 2]


def test_a_redone_round_from_another_robot_does_not_rematch():
    items = [Delivery(round_of(4, 1), ("agent", 2), m.StepPrepare(4)),
             Delivery(round_of(4, 1), SUPERVISOR, m.StepPrepare(4))]
    assert _rematches_seen(items) == [0, 1]
