"""The centralised simulator: every agent's step computed in one process (the reference).

Each agent's step is ``common.control.pipeline`` (``sense`` then ``act``), exactly the code the
agent processes run (``common.protocol.agent``); the tree is Prim's MST (``common.geometry.mst``),
which GHS must reproduce.  The distributed run must equal this one.  One step k: targets at o(k);
Q(k) and the boundary agents (fictitious boundaries); beacons (believed positions); coverage and
centroids; MST of the r-disk graph; motion limit; move (docs/architecture.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from covtrack.common.control import trajectories as tj
from covtrack.common.control.lloyd import Params, believed_position
from covtrack.common.control.pipeline import act, sense
from covtrack.common.control.tracking import boundary_agents, bounding_rect
from covtrack.common.geometry.mst import disk_graph, prim, tree_neighbours
from covtrack.common.scenario.schema import Scenario
from covtrack.common.types import Point


@dataclass
class State:
    """Positions (and headings) of the agents at the start of step ``step``."""

    step: int
    positions: dict[int, Point]
    headings: dict[int, float] = field(default_factory=dict)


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


def agent_record(i, pos, centroid, goal, cell, voronoi, mst, boundary, heading=None,
                 command=None) -> dict:
    """One agent's entry of a ``steps.jsonl`` record (shared by both modes)."""
    rec = {
        "id": i, "pos": list(pos), "centroid": list(centroid), "goal": list(goal),
        "voronoi": list(voronoi), "mst": list(mst), "boundary": bool(boundary),
        "cell": [list(v) for v in cell],
    }
    if heading is not None:
        rec["heading"] = heading
    if command is not None:
        rec["command"] = list(command)
    return rec


def step_record(k: int, agents: list[dict], targets: list[Point], rect) -> dict:
    """A full ``steps.jsonl`` record; MST edges are derived from the agents' tree neighbours."""
    edges = sorted({(min(a["id"], j), max(a["id"], j)) for a in agents for j in a["mst"]})
    return {
        "step": k,
        "agents": sorted(agents, key=lambda a: a["id"]),
        "targets": [{"id": t, "pos": list(p)} for t, p in enumerate(targets)],
        "rect": list(rect) if rect is not None else None,
        "mst_edges": [list(e) for e in edges],
    }


def _candidates(belief: dict[int, Point], r: float):
    """i -> ids that may be within r of agent i (a superset; ``heard_within`` decides).

    All agents for small teams; a k-d tree query with a little slack above 64 agents, so the
    radio model costs O(N log N) instead of O(N²) — the heard lists are the same.
    """
    ids = sorted(belief)
    if len(ids) <= 64:
        return lambda i: ids
    from scipy.spatial import cKDTree

    pts = [belief[i] for i in ids]
    hits = cKDTree(pts).query_ball_point(pts, r * (1.0 + 1e-9) + 1e-9)
    by_id = {i: [ids[n] for n in hit] for i, hit in zip(ids, hits, strict=True)}
    return by_id.__getitem__


def simulate_step(sc: Scenario, params: Params, st: State) -> tuple[dict, State]:
    """Run step ``st.step``; returns its record and the state at step k+1.

    Every agent runs ``pipeline.sense`` on the beacons it hears, the tree is Prim's MST of the
    r-disk graph of the beliefs, then every agent runs ``pipeline.act``.
    """
    k = st.step
    targets = target_positions(sc, k)
    rect, boundary = step_rect(params, st.positions, targets)
    bset = set(boundary)
    belief = {i: believed_position(p, params, k, i) for i, p in st.positions.items()}
    near = _candidates(belief, params.comm_radius)
    sensed = {i: sense(belief[i], ((j, belief[j]) for j in near(i) if j != i), rect, i in bset,
                       targets, params)
              for i in sorted(belief)}
    tree = tree_neighbours(prim(disk_graph(belief, params.comm_radius)))
    outs = {i: act(st.positions[i], st.headings.get(i, 0.0), sensed[i], tree.get(i, []), params)
            for i in sorted(belief)}
    agents = [agent_record(i, **o.report()) for i, o in outs.items()]
    nxt = {i: o.goal for i, o in outs.items()}
    return step_record(k, agents, targets, rect), State(k + 1, nxt,
                                                        {i: o.heading for i, o in outs.items()})
