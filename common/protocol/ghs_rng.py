"""GHS on less: the links of one agent that belong to the relative neighbourhood graph (RNG).

GHS (``common.protocol.ghs``) runs over the graph G of the links both ends know.  A link (i, j)
that is the heaviest side of a triangle i-j-k of G is the unique heaviest edge of a cycle, so it
is in no minimum spanning forest of G (the cycle property; weights are the strict total order
(distance, min id, max id) that GHS uses).  Dropping every such link leaves the RNG of G, which
still holds G's minimum spanning forest, so GHS over it builds the very same tree
(docs/ghs.md, "GHS on the relative neighbourhood graph").

Agent i decides for each of its links alone, from what it heard: a witness k is a link of i
lighter than (i, j) whose distance to j (from the two beacons i got) is lighter too, and whose
link with j is in G (``linked(j, k)``: always with reliable delivery; with best effort the
channel's pure function says whether both beacons between j and k arrived).  Agent j finds the
same witnesses from its side, so both ends keep or drop a link alike.  Pure: no I/O.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

from covtrack.common.geometry.mst import Weight, edge_weight
from covtrack.common.protocol.channel import Channel, passes
from covtrack.common.types import Point

Linked = Callable[[int, int], bool]


def _always(j: int, k: int) -> bool:
    return True


def rng_links(links: Mapping[int, Weight], heard: Mapping[int, Point],
              linked: Linked | None = None) -> dict[int, Weight]:
    """The links of one agent (``links``: {j: weight}, what GHS would get) that are RNG edges.

    ``heard``: the believed position of every j in ``links`` (the beacon it sent);
    ``linked(j, k)``: is link j-k in G, given that both are within r of each other (default:
    always, the reliable data plane).  Link (i, j) is dropped iff some other link (i, k) and
    the pair (j, k) are both lighter than it in the order (distance, min id, max id).
    """
    linked = linked or _always
    order = sorted(links, key=links.__getitem__)
    kept: dict[int, Weight] = {}
    for a, j in enumerate(order):
        w, pj = links[j], heard[j]
        if not any(edge_weight(j, pj, k, heard[k]) < w and linked(j, k) for k in order[:a]):
            kept[j] = w
    return {j: kept[j] for j in sorted(kept)}


def linked_by(channel: Channel | None, step: int) -> Linked | None:
    """``linked`` for ``rng_links`` at step ``step``: None (always) with reliable delivery; with
    best effort, whether the channel carries both step-k beacons between j and k — the pure
    function every agent evaluates alike (``channel.mutual``'s handshake, seen from a third)."""
    if channel is None:
        return None

    def linked(j: int, k: int) -> bool:
        a, b = ("agent", j), ("agent", k)
        return passes(channel, step, a, b, "AgentPos") and passes(channel, step, b, a, "AgentPos")

    return linked
