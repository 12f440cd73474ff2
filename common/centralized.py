"""The centralised simulator: every agent's step computed in one process (the reference).

Each agent's step is ``common.control.pipeline`` (``sense`` then ``act``), exactly the code the
agent processes run (``common.protocol.agent``); the tree is Prim's MST (``common.geometry.mst``),
which GHS must reproduce.  The distributed run must equal this one.  One step k: targets at o(k);
beacons (believed positions); MST of the r-disk graph; Q(k), the boundary agents and the targets
each agent uses (from the supervisor, or in the network information model from the agent's
tree); coverage and centroids; motion limit; move (docs/architecture.md).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

from covtrack.common.control import trajectories as tj
from covtrack.common.control.knowledge import record_rect, tree_knowledge
from covtrack.common.control.lloyd import (
    Params,
    believed_position,
    coverages,
    region_for,
    uses_network,
)
from covtrack.common.control.pipeline import Sensed, act, cover, listen
from covtrack.common.control.tracking import boundary_agents, bounding_rect
from covtrack.common.geometry.mst import minimum_spanning_forest, tree_neighbours
from covtrack.common.geometry.pairs import RadioPairs
from covtrack.common.scenario.schema import Scenario
from covtrack.common.types import Point


@dataclass
class State:
    """Positions (and headings) of the agents at the start of step ``step``."""

    step: int
    positions: dict[int, Point]
    headings: dict[int, float] = field(default_factory=dict)
    memory: dict = field(default_factory=dict)  # best effort: each agent's ``memory.Memory``


def initial_state(sc: Scenario) -> State:
    pos = {i: (float(x), float(y)) for i, (x, y) in enumerate(sc.agents.positions)}
    return State(0, pos, {i: 0.0 for i in pos})


def target_positions(sc: Scenario, k: int) -> list[Point]:
    if sc.targets is None:
        return []
    return [tuple(map(float, p)) for p in tj.positions(sc.targets.formation, sc.targets.motion, k)]


def step_rect(params: Params, positions: dict[int, Point], targets: list[Point]):
    """Q(k) and the boundary agents for the fictitious-boundaries strategy (else None, [])."""
    if params.method != "boundaries":
        return None, []
    rect = bounding_rect([*(positions[i] for i in sorted(positions)), *targets])
    return rect, boundary_agents(positions, params.sensing_radius, rect)


# the keyword fields of agent_record, as a Done message (common.protocol.messages) names them too
RECORD_FIELDS = ("cell", "voronoi", "mst", "boundary", "heading", "command", "rect",
                 "known_targets", "heard_targets", "beacons_missing", "beacons_stale")


def agent_record(i, pos, centroid, goal, *, cell, voronoi, mst, boundary, heading=None,
                 command=None, rect=None, known_targets=None, heard_targets=None,
                 beacons_missing=None, beacons_stale=None) -> dict:
    """One agent's entry of a ``steps.jsonl`` record (shared by both modes); rect and the
    targets only in the network information model, the beacon counts only in best effort."""
    rec = {
        "id": i, "pos": list(pos), "centroid": list(centroid), "goal": list(goal),
        "voronoi": list(voronoi), "mst": list(mst), "boundary": bool(boundary),
        "cell": list(map(list, cell)),
    }
    if heading is not None:
        rec["heading"] = heading
    if command is not None:
        rec["command"] = list(command)
    if rect is not None:
        rec["rect"] = list(rect)
    for key, ids in (("known_targets", known_targets), ("heard_targets", heard_targets)):
        if ids is not None:
            rec[key] = list(ids)
    for key, n in (("beacons_missing", beacons_missing), ("beacons_stale", beacons_stale)):
        if n is not None:
            rec[key] = int(n)
    return rec


def step_record(k: int, agents: list[dict], targets: list[Point] | Mapping[int, Point],
                rect) -> dict:
    """A full ``steps.jsonl`` record; MST edges are derived from the agents' tree neighbours.

    ``targets``: by id, or a list indexed by id (every target live).
    """
    edges = sorted({(min(a["id"], j), max(a["id"], j)) for a in agents for j in a["mst"]})
    by_id = targets if isinstance(targets, Mapping) else dict(enumerate(targets))
    return {
        "step": k,
        "agents": sorted(agents, key=lambda a: a["id"]),
        "targets": [{"id": t, "pos": list(by_id[t])} for t in sorted(by_id)],
        "rect": list(rect) if rect is not None else None,
        "mst_edges": [list(e) for e in edges],
    }


BATCH_MIN = 65  # from this many agents the radio, the tree and the cells are vectorised


def _reliable(params: Params, st: State, belief: dict[int, Point], targets: list[Point]):
    """(heard, tree, views, sensed) of step ``st.step`` with reliable delivery.

    Small teams: every agent's ``listen`` and ``cover``, Kruskal's tree.  From ``BATCH_MIN``
    agents the same numbers from arrays: the r-links of a k-d tree (``pairs.RadioPairs``), the
    tree of their ranked weights and all cells in one pass (``lloyd.coverages``).
    """
    r, ids = params.comm_radius, sorted(belief)
    if len(ids) < BATCH_MIN:
        heard = {i: listen(belief[i], ((j, belief[j]) for j in ids if j != i), params)
                 for i in ids}
        tree = tree_neighbours(minimum_spanning_forest(belief, r))
        views = _views(params, st.positions, belief, tree, targets)
        return heard, tree, views, _cover_each(params, belief, heard, views)
    pairs = RadioPairs.of(belief, r)
    heard = dict(zip(ids, pairs.heard(belief), strict=True))
    tree = tree_neighbours(pairs.forest())
    views = _views(params, st.positions, belief, tree, targets)
    qs = [region_for(params.method, params.area, views[i][0] if views[i][1] else None)
          for i in ids]
    covs = coverages([belief[i] for i in ids], pairs.cell_pairs(), qs,
                     [views[i][2] for i in ids], params)
    return heard, tree, views, {i: Sensed(belief[i], heard[i], views[i][1], c)
                                for i, c in zip(ids, covs, strict=True)}


def _cover_each(params: Params, belief, heard, views) -> dict:
    return {i: cover(belief[i], heard[i], *views[i][:3], params) for i in sorted(belief)}


def simulate_step(sc: Scenario, params: Params, st: State) -> tuple[dict, State]:
    """Run step ``st.step``; returns its record and the state at step k+1.

    Every agent hears the beacons from within r (``pipeline.listen``), the tree is Prim's MST
    of the r-disk graph of the beliefs, Q(k), the boundary agents and the targets come from the
    supervisor (service) or from each agent's tree (network, ``knowledge.tree_knowledge``),
    every agent covers (``pipeline.cover``, or ``_reliable``'s batch) and acts
    (``pipeline.act``).
    """
    k = st.step
    targets = target_positions(sc, k)
    belief = {i: believed_position(p, params, k, i) for i, p in st.positions.items()}
    if params.channel is not None:
        from covtrack.common.besteffort import receive_all

        heard, tree, views, counts, memory = receive_all(params, st, belief, targets)
        sensed = _cover_each(params, belief, heard, views)
    else:
        heard, tree, views, sensed = _reliable(params, st, belief, targets)
        counts, memory = {}, {}
    outs = {i: act(st.positions[i], st.headings.get(i, 0.0), sensed[i], tree.get(i, []),
                   params, views[i][3], counts.get(i)) for i in sorted(belief)}
    agents = [agent_record(i, **o.report()) for i, o in outs.items()]
    rect = (record_rect({a["id"]: a.get("rect") for a in agents}) if uses_network(params)
            else views[None])
    nxt = {i: o.goal for i, o in outs.items()}
    return step_record(k, agents, targets, rect), State(
        k + 1, nxt, {i: o.heading for i, o in outs.items()}, memory)


def _views(params: Params, positions, belief, tree, targets: list[Point],
           received=None) -> dict:
    """i -> (Q(k) or None, boundary?, targets it uses, knowledge or None); None -> the
    record's rect in the service model."""
    if not uses_network(params):
        rect, boundary = step_rect(params, positions, targets)
        bset = set(boundary)
        return {None: rect, **{i: (rect, i in bset, targets, None) for i in belief}}
    own, known = tree_knowledge(belief, tree, dict(enumerate(targets)), params.comm_radius,
                                received)
    fb = params.method == "boundaries"
    return {i: (known[i].rect, fb and known[i].is_boundary(belief[i], params.sensing_radius),
                known[i].target_positions(), (own[i], known[i])) for i in belief}
