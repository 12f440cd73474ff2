"""Convergecast and broadcast of ``Known`` over one tree, without a root (saturation).

The network information model (``common.control.knowledge``) needs, at every agent of a tree,
the union of what the tree's agents know.  GHS leaves every agent knowing its tree neighbours but
no common root, so the union is computed by *saturation* (Santoro, "Design and Analysis of
Distributed Algorithms", ch. 2): an agent that has heard from all its tree neighbours but one
sends the union of its own and what it heard ``up`` to that one; an agent that has heard from all
of them knows the tree's union (two adjacent agents get there, their ``up`` messages crossing)
and sends it ``down`` to every neighbour but the one it came from (or the other saturated one).
Every agent ends with the same union, whatever the order of delivery; a tree of n agents costs
n messages up and n − 2 down (none for an agent alone), and as many hops as twice its
eccentricity from the saturated pair.

``Saturation.handle`` returns what to send; ``result`` is set once the union is known.  Pure.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from covtrack.common.control.knowledge import Known


@dataclass(frozen=True, slots=True)
class Part:
    """One message of the saturation: ``final`` is False going up, True coming down."""

    dst: int
    final: bool
    known: Known


class Saturation:
    """One agent's side of the saturation over its tree neighbours ``neighbours``."""

    def __init__(self, own: Known, neighbours: Iterable[int]):
        self.own, self.neighbours = own, tuple(sorted(neighbours))
        self.heard: dict[int, Known] = {}
        self.up_to: int | None = None  # the neighbour our "up" went to
        self.result: Known | None = None

    def start(self) -> list[Part]:
        return self._progress()

    def handle(self, src: int, final: bool, known: Known) -> list[Part]:
        """A part from tree neighbour ``src``; anything not expected raises ValueError."""
        if src not in self.neighbours:
            raise ValueError(f"agent {src} is not a tree neighbour")
        if self.result is not None:
            raise ValueError(f"a part from {src} after the result is known")
        if final:
            if src != self.up_to:
                raise ValueError(f"a final part from {src}, who is not where we sent up")
            self.result = known
            return self._down(exclude=src)
        if src in self.heard:
            raise ValueError(f"a second part from {src}")
        self.heard[src] = known
        return self._progress()

    def _union(self) -> Known:
        union = self.own
        for j in sorted(self.heard):
            union = union.merge(self.heard[j])
        return union

    def _progress(self) -> list[Part]:
        missing = [j for j in self.neighbours if j not in self.heard]
        if not missing:  # saturated: we know the tree's union
            self.result = self._union()
            return self._down(exclude=self.up_to)
        if len(missing) == 1 and self.up_to is None:
            self.up_to = missing[0]
            return [Part(missing[0], False, self._union())]
        return []

    def _down(self, exclude: int | None) -> list[Part]:
        return [Part(j, True, self.result) for j in self.neighbours if j != exclude]
