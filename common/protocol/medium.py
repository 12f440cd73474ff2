"""The simulated radio medium: which agents can hear each other at step k.

Who hears whom is physics, not knowledge, so the world decides it: the supervisor holds every
agent's true position p_i(k) and, the localisation noise being a pure function
(``common.control.lloyd.believed_position``, seeded by (seed, step, id)), every believed
position b_i(k) as well.  The medium links i and j when ``|b_i - b_j| <= r (1 + MARGIN)``, found
with a k-d tree (``scipy.spatial.cKDTree.query_pairs``, O(N log N + pairs) instead of N^2).
That is a superset of the receiver's own radio model (``lloyd.heard_within``: the beacon of j is
used iff ``|b_j - b_i| <= r``); the receiver keeps that exact test, so a beacon from beyond r is
never used.  Why this is physics-compatible: docs/design.md, "The radio medium".

Pure (no clock, no I/O); scipy is imported when a tree is built, so agents never load it.
"""

from __future__ import annotations

from collections.abc import Mapping

from covtrack.common.control.lloyd import Params, believed_position
from covtrack.common.types import Point

MARGIN = 1e-9  # relative: covers the rounding of the tree's distances against math.hypot


def believed_positions(positions: Mapping[int, Point], params: Params,
                       step: int) -> dict[int, Point]:
    """b_i(k) for every agent, exactly as agent i computes it at step k."""
    return {i: believed_position(p, params, step, i) for i, p in positions.items()}


def pairs_within(points: Mapping[int, Point], reach: float) -> set[tuple[int, int]]:
    """Every pair (i, j), i < j, with ``|points[i] - points[j]| <= reach`` (k-d tree)."""
    ids = sorted(points)
    if len(ids) < 2:
        return set()
    from scipy.spatial import cKDTree

    tree = cKDTree([points[i] for i in ids])
    return {(ids[a], ids[b]) for a, b in tree.query_pairs(reach)}


def in_range(positions: Mapping[int, Point], params: Params,
             step: int) -> dict[int, tuple[int, ...]]:
    """For every agent, the sorted ids of the agents the medium links it with at step ``step``.

    Symmetric (j is in i's tuple iff i is in j's) and never containing i itself.
    """
    reach = params.comm_radius * (1.0 + MARGIN)
    heard: dict[int, list[int]] = {i: [] for i in positions}
    for i, j in pairs_within(believed_positions(positions, params, step), reach):
        heard[i].append(j)
        heard[j].append(i)
    return {i: tuple(sorted(js)) for i, js in heard.items()}


def target_range(positions: Mapping[int, Point], targets: Mapping[int, Point], params: Params,
                 step: int) -> tuple[dict[int, tuple[int, ...]], dict[int, tuple[int, ...]]]:
    """(by agent, by target): the targets the medium links each agent with at step ``step``,
    and the agents it links each target with — ``|b_i - o_t| <= r (1 + MARGIN)``, a superset
    of the agent's own test (``knowledge.heard_targets``).  Network information model only."""
    by_agent: dict[int, list[int]] = {i: [] for i in positions}
    by_target: dict[int, tuple[int, ...]] = {t: () for t in targets}
    ids, tids = sorted(positions), sorted(targets)
    if ids and tids:
        from scipy.spatial import cKDTree

        beliefs = believed_positions(positions, params, step)
        tree = cKDTree([beliefs[i] for i in ids])
        hits = tree.query_ball_point([targets[t] for t in tids],
                                     params.comm_radius * (1.0 + MARGIN))
        for t, hit in zip(tids, hits, strict=True):
            by_target[t] = tuple(sorted(ids[n] for n in hit))
            for n in hit:
                by_agent[ids[n]].append(t)
    return {i: tuple(sorted(ts)) for i, ts in by_agent.items()}, by_target
