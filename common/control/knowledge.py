"""The network information model (``tracking.information = "network"``): what the robots know.

The paper leaves as future work "ways to transfer information on densities functions and on the
virtual boundaries along the robot networks" (Sec. 2).  In the service model (the default) the
supervisor plays an omniscient aerial service: it computes Q(k) from every position and every
agent gets every target.  In the network model an agent knows only

- its own believed position b_i(k) and the targets it hears itself (within r of b_i(k), the same
  radio test as beacons, ``lloyd.heard_within``), and
- what its tree neighbours tell it: the agents of one tree of the minimum spanning forest of
  step k (the tree GHS builds from the beacons) combine their ``Known`` into the tree's
  ``Known`` (``common.protocol.convergecast``), exactly the union of its members' ``Known``.

From that union each agent takes Q(k) (the bounding rectangle of the tree's beliefs and of the
targets it heard), decides itself whether it is a boundary agent, and, with importance
functions, centres its density on the targets its tree knows.  ``tree_knowledge`` computes the
same union for the centralised simulator, so both runners share every number.  Pure: no I/O.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from covtrack.common.control.lloyd import heard_within
from covtrack.common.control.tracking import INFORMATION, Rect, disk_inside
from covtrack.common.types import Point

__all__ = ["INFORMATION", "Known", "heard_targets", "record_rect", "tree_knowledge"]


@dataclass(frozen=True, slots=True)
class Known:
    """What a set of agents knows: the bounding box of their beliefs and of the targets they
    heard, and those targets' positions by id."""

    rect: Rect
    targets: tuple[tuple[int, Point], ...]  # (target id, o_t(k)), sorted by id

    @classmethod
    def own(cls, belief: Point, heard: Iterable[tuple[int, Point]]) -> Known:
        """Agent i's own knowledge: b_i(k) and the targets it heard (id, o_t(k))."""
        targets = tuple(sorted((int(t), (float(p[0]), float(p[1]))) for t, p in heard))
        xs = [belief[0], *(p[0] for _, p in targets)]
        ys = [belief[1], *(p[1] for _, p in targets)]
        return cls((min(xs), max(xs), min(ys), max(ys)), targets)

    def merge(self, other: Known) -> Known:
        """The union: order-independent, so every agent of a tree ends with the same value."""
        a, b = self.rect, other.rect
        rect = (min(a[0], b[0]), max(a[1], b[1]), min(a[2], b[2]), max(a[3], b[3]))
        return Known(rect, tuple(sorted(dict(self.targets + other.targets).items())))

    @property
    def target_ids(self) -> tuple[int, ...]:
        return tuple(t for t, _ in self.targets)

    def target_positions(self) -> list[Point]:
        """The known targets' positions in id order (importance functions)."""
        return [p for _, p in self.targets]

    def is_boundary(self, belief: Point, sensing_radius: float) -> bool:
        """Agent i is a boundary agent iff B(b_i, s) is not inside the known Q(k)."""
        return not disk_inside(belief, sensing_radius, self.rect)


def heard_targets(belief: Point, targets: Iterable[tuple[int, Point]],
                  r: float) -> list[tuple[int, Point]]:
    """The targets agent i hears: within r of its belief (the radio test of beacons)."""
    return heard_within(belief, targets, r)


def tree_knowledge(beliefs: Mapping[int, Point], tree: Mapping[int, Iterable[int]],
                   targets: Mapping[int, Point], r: float,
                   received: Mapping[int, Mapping[int, Point]] | None = None,
                   ) -> tuple[dict[int, Known], dict[int, Known]]:
    """(own, known) by agent: each agent's own ``Known`` and the union over its tree.

    ``tree``: the tree neighbours of every agent (a forest; an agent without neighbours is a
    tree of its own); ``targets``: every target's true position by id; ``received`` (best
    effort): by agent, the targets whose ``TargetPos`` reached it (instead of ``targets``).
    """
    own = {i: Known.own(b, heard_targets(
        b, (targets if received is None else received[i]).items(), r))
        for i, b in beliefs.items()}
    known: dict[int, Known] = {}
    for start in sorted(beliefs):
        if start in known:
            continue
        members, stack = [], [start]
        seen = {start}
        while stack:
            i = stack.pop()
            members.append(i)
            for j in tree.get(i, ()):
                if j not in seen:
                    seen.add(j)
                    stack.append(j)
        union = own[members[0]]
        for i in members[1:]:
            union = union.merge(own[i])
        known.update(dict.fromkeys(members, union))
    return own, known


def record_rect(rects: Mapping[int, Rect | None]) -> Rect | None:
    """The ``rect`` of a step record in the network model: the Q(k) known by the most agents
    (one tree when the network is connected), ties to the one known by the lowest agent id."""
    held = {i: tuple(r) for i, r in rects.items() if r is not None}
    votes = Counter(held.values())
    if not votes:
        return None
    best = max(votes.values())
    return next(held[i] for i in sorted(held) if votes[held[i]] == best)
