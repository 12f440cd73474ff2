"""Agent i's step of Lloyd_MSTConnCtrl (paper Algorithm 2) from what agent i knows — one code.

The centralised simulator (``common.centralized``) calls these functions once per agent and the
agent protocol (``common.protocol.agent``) calls them in its handlers, so the two modes share
every number.  A step has two phases, split where the minimum spanning tree is needed:

1. ``sense``: the radio model (beacons within r, ``lloyd.heard_within``), the coverage region Q
   (the rectangle Q(k) for a boundary agent of the fictitious-boundaries strategy, else the
   fixed area), Cao's Voronoi neighbours, W_i = V_i ∩ B(p_i, s) ∩ Q and its centroid C_i
   (``lloyd.coverage``).  ``Sensed.links`` are the r-links the MST is built on.
2. The tree: Prim over the r-disk graph (centralised) or GHS over ``Sensed.links`` (agents).
3. ``act``: the Ando motion limit with the tree neighbours' beacons, then the kinematics
   (``lloyd.next_position``); the ``Outcome`` holds everything a step record reports.

The believed position (``lloyd.believed_position``) comes before ``sense``: it is what agent i
beacons, so every agent needs everyone's belief before it can sense.

In the network information model (``common.control.knowledge``) Q(k) and the targets are not
known before the tree is: phase 1 is cut in two, ``listen`` (the radio model, whose links the
tree is built on) and, once the tree has gathered what its agents know, ``cover`` (the rest of
``sense``); ``act`` then reports that knowledge.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from covtrack.common.control.knowledge import Known
from covtrack.common.control.lloyd import (
    Coverage,
    Params,
    Rect,
    coverage,
    heard_within,
    next_position,
    region_for,
)
from covtrack.common.geometry.mst import Weight, edge_weight
from covtrack.common.types import Point


@dataclass(frozen=True, slots=True)
class Sensed:
    """Phase 1 of agent i's step: its belief, the beacons it uses, W_i and C_i."""

    belief: Point  # the position agent i believes it is at (and beaconed)
    heard: dict[int, Point]  # beacons from within r, by id, in id order
    boundary: bool  # agent i is a boundary agent of Q(k) (fictitious boundaries)
    coverage: Coverage

    def links(self, agent_id: int) -> dict[int, Weight]:
        """The weighted r-links of agent i, (distance, min id, max id): GHS's neighbours."""
        return links(agent_id, self.belief, self.heard)


@dataclass(frozen=True, slots=True)
class Outcome:
    """Phase 3 of agent i's step: where it went, and what the step record reports of it.

    ``goal`` is the position reached, p_i(k+1); ``command`` the commanded goal and ``heading``
    the new heading, reported (``reported_*``) only with unicycle kinematics.
    """

    pos: Point
    goal: Point
    command: Point
    heading: float
    unicycle: bool
    sensed: Sensed
    mst: tuple[int, ...]
    knowledge: tuple[Known, Known] | None = None  # network model: (own, known over the tree)
    known_rect: Rect | None = None  # network model, fictitious boundaries: the Q(k) it knew
    counts: tuple[int, int] | None = None  # best effort: (beacons missing, beacons stale)

    def report(self) -> dict:
        """The step-record fields of agent i (the keywords of ``centralized.agent_record``
        and of ``messages.Done``, without the agent id)."""
        cov = self.sensed.coverage
        own, known = self.knowledge or (None, None)
        return {
            "pos": self.pos, "centroid": cov.centroid, "goal": self.goal,
            "cell": tuple(cov.outline()), "voronoi": cov.voronoi, "mst": self.mst,
            "boundary": self.sensed.boundary,
            "heading": self.heading if self.unicycle else None,
            "command": self.command if self.unicycle else None,
            "rect": self.known_rect,
            "known_targets": None if known is None else known.target_ids,
            "heard_targets": None if own is None else own.target_ids,
            "beacons_missing": None if self.counts is None else self.counts[0],
            "beacons_stale": None if self.counts is None else self.counts[1],
        }


def listen(belief: Point, beacons: Iterable[tuple[int, Point]], params: Params) -> dict[int, Point]:
    """The radio model: the beacons (id, believed position) from within r, by id, in id order."""
    return dict(heard_within(belief, beacons, params.comm_radius))


def links(agent_id: int, belief: Point, heard: dict[int, Point]) -> dict[int, Weight]:
    """The weighted r-links of the agent believed at ``belief``: GHS's neighbours."""
    return {j: edge_weight(agent_id, belief, j, q) for j, q in heard.items()}


def sense(
    belief: Point, beacons: Iterable[tuple[int, Point]], rect: Rect | None, boundary: bool,
    targets: Sequence[Point], params: Params,
) -> Sensed:
    """Radio model, Q, Cao's neighbours, W_i and C_i of the agent believed at ``belief``.

    ``beacons``: (id, believed position) of other agents, any superset of those within r;
    ``rect``: Q(k) if known (used only when ``boundary``); ``targets``: target positions in id
    order (importance functions).
    """
    return cover(belief, listen(belief, beacons, params), rect, boundary, targets, params)


def cover(
    belief: Point, heard: dict[int, Point], rect: Rect | None, boundary: bool,
    targets: Sequence[Point], params: Params,
) -> Sensed:
    """Q, Cao's neighbours, W_i and C_i from the beacons ``heard`` (``listen``'s result)."""
    q = region_for(params.method, params.area, rect if boundary else None)
    cov = coverage(belief, list(heard.items()), q, list(targets), params)
    return Sensed(belief, heard, boundary, cov)


def act(
    position: Point, heading: float, sensed: Sensed, tree: Sequence[int], params: Params,
    knowledge: tuple[Known, Known] | None = None, counts: tuple[int, int] | None = None,
) -> Outcome:
    """The Ando limit with the tree neighbours ``tree`` (ids, all heard: current beacons), then
    the motion; ``knowledge`` (network model) and ``counts`` (best effort) are reported."""
    partners = [sensed.heard[j] for j in tree]
    command, reached, heading = next_position(position, sensed.belief, sensed.coverage.centroid,
                                              partners, heading, params)
    rect = knowledge[1].rect if knowledge and params.method == "boundaries" else None
    return Outcome(position, reached, command, heading, params.unicycle is not None, sensed,
                   tuple(tree), knowledge, rect, counts)
