"""Tests for common.geometry.mst: Prim equals networkx's minimum spanning forest; tree links
survive a step.

Weights are the tuples (distance, min id, max id); networkx gets each edge's rank in that order
(an integer with the same order), so its MST is the unique one as well.
"""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from covtrack.common.centralized import initial_state, simulate_step
from covtrack.common.control.lloyd import Params
from covtrack.common.geometry.mst import (
    components,
    disk_graph,
    edge_weight,
    minimum_spanning_forest,
    prim,
    tree_neighbours,
)
from covtrack.common.scenario.schema import from_dict


def networkx_forest(adj) -> list[tuple[int, int]]:
    g = nx.Graph()
    g.add_nodes_from(adj)
    weights = sorted({w for nbrs in adj.values() for w in nbrs.values()})
    rank = {w: k for k, w in enumerate(weights)}
    for i, nbrs in adj.items():
        for j, w in nbrs.items():
            g.add_edge(i, j, weight=rank[w])
    return sorted((min(i, j), max(i, j)) for i, j in nx.minimum_spanning_tree(g).edges())


@st.composite
def geometric_graph(draw):
    n = draw(st.integers(1, 40))
    size = draw(st.floats(1.0, 30.0))
    xy = st.floats(0.0, size)
    pts = draw(st.lists(st.tuples(xy, xy), min_size=n, max_size=n))
    ids = draw(st.permutations(range(100, 100 + n)))  # ids need not be 0..n-1 nor sorted
    return dict(zip(ids, pts, strict=True)), draw(st.floats(0.5, 12.0))


@settings(max_examples=200, deadline=None, derandomize=True)
@given(geometric_graph())
def test_prim_equals_networkx_on_random_geometric_graphs(graph):
    positions, r = graph
    adj = disk_graph(positions, r)
    edges = prim(adj)
    assert edges == networkx_forest(adj)
    assert len(edges) == len(positions) - len(components(adj))  # a spanning forest
    assert minimum_spanning_forest(positions, r) == edges  # Kruskal, the centralised fast path


@pytest.mark.parametrize("n", [65, 300, 1000])
def test_kruskal_equals_prim_above_the_kdtree_threshold_with_and_without_ties(n):
    rng = np.random.default_rng(n)
    scattered = {i: tuple(map(float, p)) for i, p in enumerate(rng.uniform(0, 2 * n ** 0.5,
                                                                           (n, 2)))}
    side = int(n ** 0.5) + 1  # a lattice 2 m apart: every link ties with many others
    lattice = {i: (2.0 * (i % side), 2.0 * (i // side)) for i in range(n)}
    for pts in (scattered, lattice):
        for r in (2.0, 3.0, 6.0):
            assert minimum_spanning_forest(pts, r) == prim(disk_graph(pts, r))


def test_prim_kdtree_path_equals_the_pairwise_path():
    """disk_graph switches to a k-d tree above 64 agents: same adjacency, same tree."""
    rng = np.random.default_rng(5)
    pts = {i: tuple(map(float, p)) for i, p in enumerate(rng.uniform(0, 40, (300, 2)))}
    big = disk_graph(pts, 4.0)
    pairwise = {i: {} for i in pts}
    for i in pts:
        for j in pts:
            if i < j and math.dist(pts[i], pts[j]) <= 4.0:
                pairwise[i][j] = pairwise[j][i] = edge_weight(i, pts[i], j, pts[j])
    assert big == pairwise
    assert prim(big) == networkx_forest(big)


def test_equal_distances_are_broken_by_ids():
    """A unit square: all four sides tie at distance 1; the tuple weights pick (0,1),(0,2),(1,3)."""
    pts = {0: (0.0, 0.0), 1: (1.0, 0.0), 2: (0.0, 1.0), 3: (1.0, 1.0)}
    adj = disk_graph(pts, 1.0)  # the diagonals (√2) are not links
    assert prim(adj) == [(0, 1), (0, 2), (1, 3)]
    assert prim(adj) == networkx_forest(adj)
    # a lattice: every link ties; still networkx's unique tree
    lattice = {10 * r + c: (float(c), float(r)) for r in range(6) for c in range(7)}
    adj = disk_graph(lattice, 1.0)
    assert prim(adj) == networkx_forest(adj) and len(prim(adj)) == 41


def test_disconnected_graph_gives_the_spanning_forest():
    pts = {0: (0.0, 0.0), 1: (1.0, 0.0), 2: (2.5, 0.0), 7: (10.0, 0.0), 8: (10.0, 1.5),
           9: (50.0, 0.0)}
    adj = disk_graph(pts, 1.6)
    assert components(adj) == [[0, 1, 2], [7, 8], [9]]
    assert prim(adj) == [(0, 1), (1, 2), (7, 8)]
    assert tree_neighbours(prim(adj)) == {0: [1], 1: [0, 2], 2: [1], 7: [8], 8: [7]}


def test_edge_weight_is_symmetric_bit_for_bit():
    rng = np.random.default_rng(1)
    for _ in range(1000):
        p, q = tuple(rng.normal(0, 1e3, 2)), tuple(rng.normal(0, 1e3, 2))
        assert edge_weight(3, p, 9, q) == edge_weight(9, q, 3, p)


# --------------------------------------------------------------------------- links survive a step


def _random_scenario(rng: np.random.Generator, method: str) -> dict:
    """A connected r-disk graph: each agent within 0.9 r of an earlier one, spacing >= 0.5 m."""
    r = 6.0
    pts = [(0.0, 0.0)]
    while len(pts) < int(rng.integers(2, 9)):
        base = pts[int(rng.integers(len(pts)))]
        ang, d = rng.uniform(0, 2 * math.pi), rng.uniform(0.5, 0.9 * r)
        p = (base[0] + d * math.cos(ang), base[1] + d * math.sin(ang))
        if min(math.dist(p, q) for q in pts) >= 0.5:
            pts.append((round(p[0], 6), round(p[1], 6)))
    targets = [list(map(float, t)) for t in rng.uniform(-8, 8, (int(rng.integers(1, 6)), 2))]
    sc = {
        "run": {"steps": 12, "seed": int(rng.integers(1000))},
        "agents": {"positions": [list(p) for p in pts], "sensing_radius_m": 3.0,
                   "comm_radius_m": r},
        "tracking": {"method": method},
        "targets": {"formation": {"kind": "points", "points": targets},
                    "motion": {"kind": "linear",
                               "velocity_m_per_step": list(map(float, rng.uniform(-0.6, 0.6, 2)))}},
    }
    if method != "boundaries":
        lo = np.min(np.vstack([pts, targets]), axis=0) - 5.0
        hi = np.max(np.vstack([pts, targets]), axis=0) + 5.0
        sc["tracking"]["area"] = [float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])]
    return sc


@pytest.mark.parametrize("method", ["boundaries", "importance", "static"])
def test_every_tree_link_is_kept_through_random_centralised_runs(method):
    rng = np.random.default_rng({"boundaries": 0, "importance": 1, "static": 2}[method])
    checked = 0
    for _ in range(12):
        sc = from_dict(_random_scenario(rng, method))
        params = Params.from_scenario(sc)
        state = initial_state(sc)
        for _ in range(sc.run.steps):
            record, nxt = simulate_step(sc, params, state)
            for i, j in record["mst_edges"]:
                # strictly <= r (the r-disk graph's own test), not just r + 1e-9
                assert math.dist(nxt.positions[i], nxt.positions[j]) <= params.comm_radius
                checked += 1
            # the tree is the MST of this step's r-disk graph, and it spans it (connected)
            adj = disk_graph(state.positions, params.comm_radius)
            assert [tuple(e) for e in record["mst_edges"]] == networkx_forest(adj)
            assert len(components(adj)) == 1
            state = nxt
    assert checked > 300
