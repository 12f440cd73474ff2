"""What an agent does with the data-plane messages it lacks (best-effort delivery).

A beacon missing at step k (its sender is in the agent's radio range, the channel dropped it,
``common.protocol.channel``) is replaced by the last beacon received from that agent if it is
at most ``max_age_steps`` old (its position as then), else that agent is unheard.  A missing
``Rect`` is replaced by the last one within that age, else the agent covers as a non-boundary
agent (Q = its own sensing disk).  A missing ``TargetPos`` (importance functions) is the last
known within that age, else unknown.  ``max_age_steps = 0`` never reuses anything.  The memory
crosses steps; ``receive`` is the one rule both runners apply, so they agree.  Stale beacons are
for coverage (Voronoi, Cao) only: the tree is built from current beacons both ends got.  Pure.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

from covtrack.common.types import Point

Rect = tuple[float, float, float, float]


@dataclass(frozen=True, slots=True)
class Memory:
    """The last copy received of each source: (step, value) by agent / target id, and the
    last rectangle.  Never mutated: ``receive`` returns the next one."""

    beacons: Mapping[int, tuple[int, Point]] = field(default_factory=dict)
    targets: Mapping[int, tuple[int, Point]] = field(default_factory=dict)
    rect: tuple[int, Rect] | None = None


@dataclass(frozen=True, slots=True)
class Received:
    """What agent i uses at step k: current beacons, then stale ones, by id; the targets; the
    rectangle and whether it covers as a boundary agent; the counts; the next memory."""

    beacons: dict[int, Point]
    current: frozenset[int]  # senders whose step-k beacon arrived
    targets: dict[int, Point]
    rect: Rect | None
    boundary: bool
    missing: int  # beacons expected (the radio range) that did not arrive
    stale: int  # of those, replaced from memory
    memory: Memory


def _recall(old: Mapping[int, tuple[int, Point]], ids: Iterable[int], k: int,
            max_age: int) -> dict[int, Point]:
    return {j: old[j][1] for j in ids if j in old and 0 < k - old[j][0] <= max_age}


def _remember(old: Mapping[int, tuple[int, Point]], fresh: Mapping[int, Point],
              k: int) -> dict[int, tuple[int, Point]]:
    return {**old, **{j: (k, p) for j, p in fresh.items()}}


def receive(memory: Memory, k: int, max_age: int, expected: Iterable[int],
            beacons: Mapping[int, Point], *, wanted_targets: Iterable[int],
            targets: Mapping[int, Point], boundary: bool, rect: Rect | None,
            recall_targets: bool = True) -> Received:
    """Agent i's data plane at step k.

    ``expected``: the other agents of its radio range; ``beacons``: the step-k beacons that
    arrived; ``wanted_targets`` / ``targets``: the targets it listens to and those whose
    ``TargetPos`` arrived; ``boundary``: it is a boundary agent, ``rect`` the ``Rect`` that
    arrived (None: none did); ``recall_targets``: targets may be reused (not in the network
    information model, whose union over the tree needs one position per target)."""
    lost = [j for j in expected if j not in beacons]
    stale = _recall(memory.beacons, lost, k, max_age)
    heard = dict(sorted({**beacons, **stale}.items()))
    gone = [t for t in wanted_targets if t not in targets]
    old_t = _recall(memory.targets, gone, k, max_age) if recall_targets else {}
    used = rect
    if boundary and rect is None and memory.rect and 0 < k - memory.rect[0] <= max_age:
        used = memory.rect[1]
    nxt = Memory(_remember(memory.beacons, beacons, k), _remember(memory.targets, targets, k),
                 (k, rect) if rect is not None else memory.rect)
    return Received(heard, frozenset(beacons), dict(sorted({**targets, **old_t}.items())), used,
                    boundary and used is not None, len(lost), len(stale), nxt)
