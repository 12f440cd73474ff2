"""The r-disk graph of a large team as arrays: the radio model and the MST of the centralised step.

One k-d tree query gives the candidate pairs (a superset); each pair's distance is
``math.hypot`` of the coordinate differences — the number ``lloyd.heard_within``,
``mst.edge_weight`` and ``voronoi._candidates`` compute for it (hypot of negated differences is
the same bit for bit) — and the exact ``d <= r`` test keeps the links.  From them:

- ``RadioPairs.heard``: what every agent hears (``pipeline.listen``), as dicts in id order;
- ``RadioPairs.forest``: ``mst.minimum_spanning_forest``, edge for edge.  The link weights
  (distance, min id, max id) are a strict total order; their ranks (1..E) are handed to scipy's
  ``minimum_spanning_tree``, so the forest is the unique one of those weights, whatever
  algorithm scipy runs;
- the pairs as ``batch_fan.limited_cells`` takes them (relative coordinates and distances).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def exact_hypot(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """math.hypot elementwise (numpy's hypot rounds differently in ~0.6 % of cases)."""
    return np.array(list(map(math.hypot, x.tolist(), y.tolist())), dtype=float)


def _dense_rank(x: np.ndarray) -> np.ndarray:
    """0, 1, 2, … by value (equal values, -0.0 and 0.0 included, share a rank)."""
    o = np.argsort(x)
    new = np.ones(len(o), dtype=np.int64)
    new[1:] = x[o][1:] != x[o][:-1]
    rank = np.empty(len(o), dtype=np.int64)
    rank[o] = np.cumsum(new) - 1
    return rank


def lex_order(*keys: np.ndarray) -> np.ndarray:
    """``np.lexsort(keys[::-1])`` (first key first) for keys whose rows are unique, ~2x faster:
    float keys become their dense ranks, all keys one exact int64 key, sorted once (unique
    keys: one order, whatever the sort's stability).  lexsort when it would not fit 62 bits."""
    ints = [_dense_rank(k) if k.dtype.kind == "f" else k.astype(np.int64) for k in keys]
    size = 1
    for k in ints:
        if len(k) and k.min() < 0:
            return np.lexsort(keys[::-1])
        size *= int(k.max(initial=0)) + 1
    if size >= 2**62:
        return np.lexsort(keys[::-1])
    key = np.zeros(len(keys[0]), dtype=np.int64)
    for k in ints:
        key = key * (int(k.max(initial=0)) + 1) + k
    return np.argsort(key)


def nearest_first(owner: np.ndarray, d: np.ndarray, other: np.ndarray) -> np.ndarray:
    """``lex_order(owner, d, other)`` (rows unique in (owner, other)).  When the rows already
    come sorted by (owner, other), as ``RadioPairs`` makes them, two stable sorts do it (by d,
    which keeps the other-order of ties, then by owner: a radix sort), 1.5x faster."""
    step = (owner[1:] > owner[:-1]) | ((owner[1:] == owner[:-1]) & (other[1:] > other[:-1]))
    if not step.all():
        return lex_order(owner, d, other)
    o = np.argsort(d, kind="stable")
    own = owner[o]
    if len(own) and 0 <= own.min() and own.max() < 2**16:
        own = own.astype(np.uint16)
    return o[np.argsort(own, kind="stable")]


@dataclass(frozen=True)
class RadioPairs:
    """Directed links (owner, other) with distance <= r, sorted by owner then other (index
    order = id order: ``ids`` ascending); qx, qy = p_other − p_owner, d = math.hypot(qx, qy)."""

    ids: list[int]
    owner: np.ndarray
    other: np.ndarray
    qx: np.ndarray
    qy: np.ndarray
    d: np.ndarray

    @classmethod
    def of(cls, positions: dict[int, tuple[float, float]], r: float) -> RadioPairs:
        from scipy.spatial import cKDTree

        ids = sorted(positions)
        pts = np.array([positions[i] for i in ids], dtype=float).reshape(-1, 2)
        ab = cKDTree(pts).query_pairs(r * (1.0 + 1e-9) + 1e-9, output_type="ndarray")
        a, b = ab[:, 0], ab[:, 1]
        qx, qy = pts[b, 0] - pts[a, 0], pts[b, 1] - pts[a, 1]
        d = exact_hypot(qx, qy)
        k = d <= r
        a, b, qx, qy, d = a[k], b[k], qx[k], qy[k], d[k]
        owner, other = np.concatenate([a, b]), np.concatenate([b, a])
        o = np.argsort(owner * len(ids) + other)  # keys are unique
        qx, qy = np.concatenate([qx, -qx])[o], np.concatenate([qy, -qy])[o]
        return cls(ids, owner[o], other[o], qx, qy, np.concatenate([d, d])[o])

    def heard(self, beliefs: dict[int, tuple[float, float]]) -> list[dict]:
        """For each agent (in id order): {id: belief} of the agents it hears, in id order."""
        ids = self.ids
        other = self.other.tolist()
        oid = other if ids == list(range(len(ids))) else list(map(ids.__getitem__, other))
        opos = list(map([beliefs[i] for i in ids].__getitem__, other))
        ends = np.cumsum(np.bincount(self.owner, minlength=len(ids))).tolist()
        return [dict(zip(oid[a:b], opos[a:b], strict=True))
                for a, b in zip([0, *ends[:-1]], ends, strict=True)]

    def cell_pairs(self):
        """(owner index, other id, qx, qy, d): ``batch_fan.limited_cells``' pairs."""
        ids = np.asarray(self.ids, dtype=np.int64)
        return self.owner, ids[self.other], self.qx, self.qy, self.d

    def forest(self) -> list[tuple[int, int]]:
        """``mst.minimum_spanning_forest`` of the same positions and r: sorted (i, j), i < j."""
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import minimum_spanning_tree

        m = len(self.ids)
        k = np.flatnonzero(self.owner < self.other)
        a, b, d = self.owner[k], self.other[k], self.d[k]
        rank = np.empty(len(k))  # (a, b) come sorted: a stable sort by d sorts by (d, a, b)
        rank[np.argsort(d, kind="stable")] = np.arange(1.0, len(k) + 1.0)
        tree = minimum_spanning_tree(coo_matrix((rank, (a, b)), shape=(m, m)).tocsr()).tocoo()
        ids = self.ids
        return sorted((ids[min(i, j)], ids[max(i, j)])
                      for i, j in zip(tree.row.tolist(), tree.col.tolist(), strict=True))
