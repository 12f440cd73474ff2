"""The cell of one agent: ``Piece`` (one fan piece of W_i) and ``Cell`` (``voronoi`` re-exports
both).

A ``Cell`` is immutable and compares, hashes and prints by its seven fields.  Cells built by
``batch_fan.limited_cells`` for a large team are *deferred*: their polygon, tags and pieces
are made from the batch's arrays the first time one of them is read.  The centralised step of
a large team reads only the neighbours (and the outline, which the batch makes), so it does
not build ~25 000 tuples per step that nothing reads (and the cyclic garbage collector does
not walk them: a fifth of that step).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import FrozenInstanceError
from typing import NamedTuple

from covtrack.common.types import Point


class Piece(NamedTuple):
    """One fan piece of W_i, relative to p_i: a triangle (0, a, b) or a sector of the disk.

    A named tuple (immutable, like ``Cell``): a cell has several and they are built 5x faster.
    """

    kind: str  # "tri" | "sec"
    a: Point  # tri: first vertex; sec: start point on the circle
    b: Point  # tri: second vertex; sec: end point on the circle
    tag: int  # tri: edge tag; sec: EDGE_FREE
    angle: float = 0.0  # sec: counter-clockwise opening angle in (0, 2π]


Body = tuple[tuple[Point, ...], tuple[int, ...], tuple[Piece, ...]]


class Cell:
    """The limited Voronoi cell of one agent.

    center: p_i (absolute); radius: sensing radius s (math.inf: no disk); polygon: V_i ∩ Q (or
    ∩ free box), CCW, relative to p_i; tags[k]: the tag of edge polygon[k] -> polygon[k+1];
    pieces: the fan of W_i = polygon ∩ B(0, s); neighbours: the Voronoi neighbours whose
    bisector bounds W_i; candidates_used: how many known agents Cao's criterion examined.
    """

    __slots__ = ("center", "radius", "neighbours", "candidates_used", "_body", "_source")
    FIELDS = ("center", "radius", "polygon", "tags", "pieces", "neighbours", "candidates_used")

    def __init__(self, center: Point, radius: float, polygon: tuple[Point, ...],
                 tags: tuple[int, ...], pieces: tuple[Piece, ...], neighbours: tuple[int, ...],
                 candidates_used: int) -> None:
        put = object.__setattr__
        put(self, "center", center)
        put(self, "radius", radius)
        put(self, "neighbours", neighbours)
        put(self, "candidates_used", candidates_used)
        put(self, "_body", (polygon, tags, pieces))
        put(self, "_source", None)

    @classmethod
    def deferred(cls, center: Point, radius: float, neighbours: tuple[int, ...],
                 candidates_used: int, source: Callable[[], Body]) -> Cell:
        """A cell whose (polygon, tags, pieces) ``source()`` makes when first read."""
        cell = cls(center, radius, (), (), (), neighbours, candidates_used)
        object.__setattr__(cell, "_body", None)
        object.__setattr__(cell, "_source", source)
        return cell

    def _parts(self) -> Body:
        body = self._body
        if body is None:
            body = self._source()
            object.__setattr__(self, "_body", body)
            object.__setattr__(self, "_source", None)
        return body

    @property
    def polygon(self) -> tuple[Point, ...]:
        return self._parts()[0]

    @property
    def tags(self) -> tuple[int, ...]:
        return self._parts()[1]

    @property
    def pieces(self) -> tuple[Piece, ...]:
        return self._parts()[2]

    def astuple(self) -> tuple:
        return tuple(getattr(self, f) for f in self.FIELDS)

    def __setattr__(self, name: str, value) -> None:
        raise FrozenInstanceError(f"cannot assign to field {name!r}")

    def __delattr__(self, name: str) -> None:
        raise FrozenInstanceError(f"cannot delete field {name!r}")

    def __eq__(self, other) -> bool:
        return self.astuple() == other.astuple() if isinstance(other, Cell) else NotImplemented

    def __hash__(self) -> int:
        return hash(self.astuple())

    def __repr__(self) -> str:
        return "Cell(" + ", ".join(f"{f}={getattr(self, f)!r}" for f in self.FIELDS) + ")"
