"""Minimum spanning tree of the r-disk communication graph (paper Algorithm 1, Prim).

Edge weight = (distance, min id, max id), compared lexicographically: weights are unique, so the
MST is unique and equals what GHS (``common.protocol.ghs``) and networkx find.  Prim's algorithm
grows the tree from the lowest id; a disconnected graph yields its minimum spanning forest (one
tree per component, each grown from its lowest id).  ``minimum_spanning_forest`` finds the same
forest with Kruskal, without building the adjacency (the centralised step's fast path).
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Mapping

from covtrack.common.types import Point

Weight = tuple[float, int, int]


def edge_weight(i: int, pi: Point, j: int, pj: Point) -> Weight:
    """The unique weight of link (i, j); symmetric bit for bit (hypot of negated differences)."""
    d = math.hypot(pi[0] - pj[0], pi[1] - pj[1])
    return (d, min(i, j), max(i, j))


def disk_graph(positions: Mapping[int, Point], r: float) -> dict[int, dict[int, Weight]]:
    """Adjacency {i: {j: weight}} of the r-disk graph (links with distance <= r)."""
    ids = sorted(positions)
    adj: dict[int, dict[int, Weight]] = {i: {} for i in ids}
    if len(ids) > 64:
        return _disk_graph_kdtree(positions, ids, r, adj)
    for a, i in enumerate(ids):
        for j in ids[a + 1 :]:
            w = edge_weight(i, positions[i], j, positions[j])
            if w[0] <= r:
                adj[i][j] = w
                adj[j][i] = w
    return adj


def _disk_graph_kdtree(positions, ids, r, adj):
    from scipy.spatial import cKDTree

    pts = [positions[i] for i in ids]
    for a, b in cKDTree(pts).query_pairs(r * (1 + 1e-12)):
        i, j = ids[a], ids[b]
        w = edge_weight(i, positions[i], j, positions[j])
        if w[0] <= r:
            adj[i][j] = w
            adj[j][i] = w
    return adj


def prim(adj: Mapping[int, Mapping[int, Weight]]) -> list[tuple[int, int]]:
    """Minimum spanning forest edges (i < j), sorted; Prim with a binary heap."""
    seen: set[int] = set()
    edges: list[tuple[int, int]] = []
    for root in sorted(adj):
        if root in seen:
            continue
        seen.add(root)
        heap = [(w, root, j) for j, w in adj[root].items()]
        heapq.heapify(heap)
        while heap:
            w, i, j = heapq.heappop(heap)
            if j in seen:
                continue
            seen.add(j)
            edges.append((min(i, j), max(i, j)))
            for k, wk in adj[j].items():
                if k not in seen:
                    heapq.heappush(heap, (wk, j, k))
    return sorted(edges)


def minimum_spanning_forest(positions: Mapping[int, Point], r: float) -> list[tuple[int, int]]:
    """``prim(disk_graph(positions, r))`` without building the adjacency: Kruskal over the
    r-links sorted by their unique weights, with a union-find.  The weights are a strict total
    order, so the forest is the same edge for edge (``tests/test_mst.py``); above 64 agents
    the links come from a k-d tree, as in ``disk_graph``."""
    ids = sorted(positions)
    if len(ids) > 64:
        from scipy.spatial import cKDTree

        pairs = cKDTree([positions[i] for i in ids]).query_pairs(r * (1 + 1e-12),
                                                                  output_type="ndarray")
        links = [(ids[a], ids[b]) for a, b in pairs.tolist()]
    else:
        links = [(i, j) for a, i in enumerate(ids) for j in ids[a + 1:]]
    weighted = []
    for i, j in links:
        w = edge_weight(i, positions[i], j, positions[j])
        if w[0] <= r:
            weighted.append(w)
    weighted.sort()
    parent = {i: i for i in ids}

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    edges = []
    for _, i, j in weighted:
        a, b = root(i), root(j)
        if a != b:
            parent[max(a, b)] = min(a, b)
            edges.append((i, j))
    return sorted(edges)


def tree_neighbours(edges: list[tuple[int, int]]) -> dict[int, list[int]]:
    """{i: sorted tree neighbours} from an edge list."""
    out: dict[int, list[int]] = {}
    for i, j in edges:
        out.setdefault(i, []).append(j)
        out.setdefault(j, []).append(i)
    return {i: sorted(v) for i, v in out.items()}


def components(adj: Mapping[int, Mapping[int, Weight]]) -> list[list[int]]:
    """Connected components (sorted ids, sorted by their smallest id)."""
    seen: set[int] = set()
    comps = []
    for root in sorted(adj):
        if root in seen:
            continue
        stack, comp = [root], []
        seen.add(root)
        while stack:
            i = stack.pop()
            comp.append(i)
            for j in adj[i]:
                if j not in seen:
                    seen.add(j)
                    stack.append(j)
        comps.append(sorted(comp))
    return comps
