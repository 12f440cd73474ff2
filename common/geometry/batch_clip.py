"""Cao's loop for many cells at once: ``voronoi.limited_cell``'s clipping, vectorised over cells.

The polygons of all cells are rows of padded arrays (x, y, edge tag, edge offset; ``n`` vertices
per row).  Pass k clips every cell still running by its k-th nearest candidate, so a step of
1000 cells is ~10–30 passes of numpy operations instead of ~8000 Python clips.

Bit for bit the scalar code (``clipping.clip_clean``, ``voronoi.limited_cell``): every number is
made by the same IEEE operations in the same order (a − b, a·b, a / b and sqrt are correctly
rounded in numpy as in Python), comparisons are the same ones (``a <= tol``, ``d > stop``;
``max``/``min`` of Python become ``where`` with Python's tie rule), and the distances come in
from ``math.hypot`` (numpy's ``hypot`` differs from it in ~0.6 % of cases).  ``dedupe`` runs
after every clip; the scalar code's ``clean`` shortcut skips it only where it would drop
nothing.  ``tests/test_batch_cells.py`` checks the equality on random and degenerate teams.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from covtrack.common.geometry.clipping import EPS
from covtrack.common.geometry.pairs import nearest_first
from covtrack.common.geometry.voronoi import _STOP_SLACK as STOP_SLACK
from covtrack.common.geometry.voronoi import EDGE_AREA, EDGE_FREE


@dataclass
class Rows:
    """Convex polygons as padded rows: v[r, k] = (x, y, tag, offset) of vertex k of row r for
    k < n[r]; tag and offset (NaN: none) belong to edge k (vertex k -> k + 1).  Tags are agent
    ids or EDGE_*, exact as floats (|id| < 2**53)."""

    v: np.ndarray  # (rows, width, 4)
    n: np.ndarray  # (rows,)

    def take(self, rows) -> Rows:
        return Rows(self.v[rows], self.n[rows])

    def width(self) -> int:
        return self.v.shape[1]

    def widen(self, w: int) -> Rows:
        if w <= self.v.shape[1]:
            return self
        out = np.zeros((len(self.n), w, 4))
        out[:, :self.v.shape[1]] = self.v
        return Rows(out, self.n)

    def put(self, rows, other: Rows) -> None:
        self.v[rows, :other.v.shape[1]] = other.v
        self.n[rows] = other.n

    def valid(self) -> np.ndarray:
        return np.arange(self.v.shape[1])[None, :] < self.n[:, None]


def start_rows(centers: np.ndarray, radius: float, rects: list) -> Rows:
    """``voronoi._start`` for every cell: Q relative to p_i, or the box just around B(p_i, s)."""
    m = len(centers)
    box = np.array([r is None for r in rects], dtype=bool)
    if box.any() and not math.isfinite(radius):
        raise ValueError("limited_cell: an infinite radius needs a bounding rectangle")
    h = radius * 1.000001 if math.isfinite(radius) else 0.0
    lim = np.array([(-h, h, -h, h) if r is None else r for r in rects], dtype=float)
    lim = lim.reshape(m, 4)
    ox = np.where(box, 0.0, centers[:, 0])
    oy = np.where(box, 0.0, centers[:, 1])
    x0, x1 = lim[:, 0] - ox, lim[:, 1] - ox
    y0, y1 = lim[:, 2] - oy, lim[:, 3] - oy
    v = np.empty((m, 4, 4))
    v[:, :, 0] = np.stack([x0, x1, x1, x0], axis=1)
    v[:, :, 1] = np.stack([y0, y0, y1, y1], axis=1)
    v[:, :, 2] = np.where(box, EDGE_FREE, EDGE_AREA)[:, None]
    v[:, :, 3] = np.nan
    return Rows(v, np.full(m, 4, dtype=np.intp))


def _next(n: np.ndarray, w: int) -> np.ndarray:
    """Index of each vertex's successor (k + 1, or 0 after the last vertex of the row)."""
    nb = np.arange(1, w + 1)[None, :]
    return np.where(nb < n[:, None], nb, 0)


def _succ(a: np.ndarray, n: np.ndarray) -> np.ndarray:
    """a[r, k + 1], with the row's vertex 0 after its last one (rows with n >= 1)."""
    out = np.empty_like(a)
    out[:, :-1] = a[:, 1:]
    out[np.arange(len(n)), n - 1] = a[:, 0]
    return out


def reach(p: Rows, radius: float) -> np.ndarray:
    """``voronoi._reach``: min(s, largest |vertex|) of each (non-empty) row."""
    x, y = p.v[:, :, 0], p.v[:, :, 1]
    far = np.sqrt(np.where(p.valid(), x * x + y * y, -np.inf).max(axis=1))
    return np.where(far < radius, far, radius)  # Python's min(s, far)


def _gather(m: int, w: int, parts) -> Rows:
    """Rows of width w from (flat index row * w + column, values) parts."""
    v = np.zeros((m * w, 4))
    for at, val in parts:
        v[at] = val
    return Rows(v.reshape(m, w, 4), np.zeros(m, dtype=np.intp))


def outside(p: Rows, nx, ny, c):
    """Signed distances d of the vertices to the lines, their tolerance, and which rows have a
    vertex with d > tol (the rows a clip changes; ``clip_clean`` returns the others as they are).
    """
    d = (nx[:, None] * p.v[:, :, 0] + ny[:, None] * p.v[:, :, 1]) - c[:, None]
    tol = (EPS * (1.0 + np.abs(c)))[:, None]
    return d, tol, (~(d <= tol) & p.valid()).any(axis=1)


def clip_rows(p: Rows, d, tol, c, tag, clean) -> Rows:
    """``clipping.clip_clean`` of row r by the half-plane with distances d (``outside``) and
    offset c[r]; the new edge gets tag[r].  ``clean`` rows (no zero-length edge) are deduped
    only if an edge at a new vertex is short (``short_edge_at``), the others always."""
    m, w, _ = p.v.shape
    valid = p.valid()
    db = _succ(d, p.n)
    ina = (d <= tol) & valid
    cut = np.where(ina, db > tol, db <= tol) & valid
    cnt = ina.astype(np.intp) + cut
    pos = np.cumsum(cnt, axis=1) - cnt
    n = pos[:, -1] + cnt[:, -1]
    w2 = max(int(n.max()), 1)
    vf, df, posf = p.v.reshape(-1, 4), d.ravel(), pos.ravel()
    fa, fc = np.flatnonzero(ina), np.flatnonzero(cut)  # edge fc crosses the line: a cut point
    rc = fc // w
    kb = fc + 1
    kb = np.where(kb - rc * w < p.n[rc], kb, rc * w)
    da, a, b = df[fc], vf[fc], vf[kb]
    u = (da / (da - df[kb]))[:, None]
    inside = ina.ravel()[fc]
    new = np.where(inside[:, None], np.stack([tag[rc], c[rc]], axis=1), a[:, 2:])
    cv = np.concatenate([a[:, :2] + u * (b[:, :2] - a[:, :2]), new], axis=1)
    at = posf[fc] + inside  # where the cut points go in their rows
    out = _gather(m, w2, [((fa // w) * w2 + posf[fa], vf[fa]), (rc * w2 + at, cv)])
    out.n = n
    redo = ~clean | (n < 3)
    redo[rc[_short_at(out, rc, at)]] = True
    if redo.all():
        return dedupe_rows(out)
    if redo.any():
        i = np.flatnonzero(redo)
        out.put(i, dedupe_rows(out.take(i)))
    return out


def _short_at(p: Rows, r, k) -> np.ndarray:
    """Whether the edge ending or starting at vertex k of row r is zero-length (to EPS)."""
    n = p.n[r]
    xy = p.v[:, :, :2]
    here = xy[r, k]
    before, after = xy[r, np.where(k > 0, k - 1, n - 1)], xy[r, np.where(k + 1 < n, k + 1, 0)]
    return ((np.abs(before - here) <= EPS).all(axis=1)
            | (np.abs(here - after) <= EPS).all(axis=1))


def dedupe_rows(p: Rows) -> Rows:
    """``clipping.dedupe``: drop each vertex equal (to EPS) to its successor; < 3 left: empty."""
    valid = p.valid()
    xy = p.v[:, :, :2]
    drop = (np.abs(xy - _succ(xy, p.n)) <= EPS).all(axis=2) & valid
    if drop.any():
        keep = valid & ~drop
        pos = np.cumsum(keep, axis=1) - keep
        m, w = keep.shape
        f = np.flatnonzero(keep)
        out = _gather(m, w, [((f // w) * w + pos.ravel()[f], p.v.reshape(-1, 4)[f])])
        out.n = keep.sum(axis=1)
        p = out
    p.n = np.where(p.n < 3, 0, p.n)
    return p


def _short_edges(p: Rows) -> np.ndarray:
    """Rows with a zero-length edge (which ``dedupe`` would drop)."""
    xy = p.v[:, :, :2]
    return ((np.abs(xy - _succ(xy, p.n)) <= EPS).all(axis=2) & p.valid()).any(axis=1)


def cao_rows(centers: np.ndarray, radius: float, rects: list, pairs, safety: float):
    """``voronoi.limited_cell``'s loop for every cell: (final Rows, candidates used per cell).

    ``pairs`` = (owner, other, qx, qy, d): cell ``owner`` knows agent id ``other`` at
    (qx, qy) relative to its centre, d = math.hypot(qx, qy); any order.  A row is clipped
    only where the half-plane cuts it, or before its first dedupe (``clean`` of the scalar loop).
    """
    owner, other, qx, qy, d = pairs
    m = len(centers)
    final = start_rows(centers, radius, rects)
    stop = 2.0 * (reach(final, radius) + safety)
    sel = np.flatnonzero(~(d > stop[owner] * STOP_SLACK))
    sel = sel[nearest_first(owner[sel], d[sel], other[sel])]  # each cell's candidates
    ncand = np.bincount(owner[sel], minlength=m)
    first = np.cumsum(ncand) - ncand
    used = np.zeros(m, dtype=np.intp)
    live = np.flatnonzero(ncand > 0)
    cur, stop, k = final.take(live), stop[live], 0
    dirty = _short_edges(cur)
    while len(live):
        idx = sel[first[live] + k]
        dk = d[idx]
        go = ~(dk > stop)
        used[live[go]] += 1
        with np.errstate(divide="ignore", invalid="ignore"):  # coincident: no bisector
            off = 0.5 * dk - safety
            off = np.where(0.0 > off, 0.0, off)
            dist, tol, cuts = outside(cur, qx[idx] / dk, qy[idx] / dk, off)
        j = np.flatnonzero(go & ~(dk <= EPS) & (cuts | dirty))
        if len(j):
            new = clip_rows(cur.take(j), dist[j], tol[j], off[j], other[idx[j]] * 1.0,
                            ~dirty[j])
            cur = cur.widen(new.width())
            cur.put(j, new)
            dirty[j] = False
            with np.errstate(invalid="ignore"):
                stop[j] = np.where(new.n > 0, 2.0 * (reach(new, radius) + safety), stop[j])
        k += 1
        done = ~go | (cur.n == 0) | (k >= ncand[live])
        if done.any():
            final = final.widen(cur.width())
            final.put(live[done], cur.take(done))
            live, cur, stop, dirty = live[~done], cur.take(~done), stop[~done], dirty[~done]
    return final, used
