"""``voronoi.fan``, the cells and their constant-density centroids, vectorised over many cells.

``limited_cells`` is ``[voronoi.limited_cell(...) for each cell]`` for a whole team in one pass
(``batch_clip.cao_rows``), and ``uniform_centroids`` is ``density.centroid(cell,
density.uniform_moments(cell.pieces, s))`` for each of them; both bit for bit (same IEEE
operations in the same order; transcendental functions — hypot, atan2, sin, cos — are Python's
``math`` on the few values that need them, as numpy's may round differently; per-cell sums are
sequential, ``cumsum``, not pairwise).  The centralised step uses them for large teams; every
agent process, and small teams, use the scalar code (``tests/test_batch_cells.py``).
"""

from __future__ import annotations

import math
from functools import partial

import numpy as np

from covtrack.common.geometry.batch_clip import EPS, Rows, _next, cao_rows
from covtrack.common.geometry.pairs import exact_hypot as _hypot
from covtrack.common.geometry.voronoi import EDGE_FREE, LENGTH_TOL, Cell, Piece

TWO_PI = 2.0 * math.pi


def _edges(p: Rows):
    """Every polygon edge a -> b, grouped by row: (row, ax, ay, bx, by, tag, offset)."""
    r, k = np.nonzero(p.valid())
    a, b = p.v[r, k], p.v[r, _next(p.n, p.width())[r, k]]
    return r, a[:, 0], a[:, 1], b[:, 0], b[:, 1], a[:, 2].astype(np.int64), a[:, 3]


def _chords(edges, s: float):
    """The part of each edge inside B(0, s), as ``voronoi.fan`` clips it; kept edges only."""
    r, ax, ay, bx, by, tag, off = edges
    if not math.isfinite(s):
        return r, ax, ay, bx, by, tag
    ex, ey = bx - ax, by - ay
    qa = ex * ex + ey * ey
    ok = ~(qa <= EPS * EPS)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -(ax * ex + ay * ey) / qa
        h = off.copy()
        need = np.flatnonzero(ok & np.isnan(off))  # edges of Q or of the free box
        h[need] = _hypot(ax[need] + t[need] * ex[need], ay[need] + t[need] * ey[need])
        gap = (s - h) * (s + h)
        ok &= ~(gap <= 0.0)
        root = np.sqrt(gap / qa)
    u0, u1 = t - root, t + root
    u0, u1 = np.where(u0 > 0.0, u0, 0.0), np.where(u1 < 1.0, u1, 1.0)
    ok &= ~(u1 <= u0)
    ax, ay, ex, ey, u0, u1 = ax[ok], ay[ok], ex[ok], ey[ok], u0[ok], u1[ok]
    return r[ok], ax + u0 * ex, ay + u0 * ey, ax + u1 * ex, ay + u1 * ey, tag[ok]


def _arcs(tris, m: int, s: float):
    """``voronoi._with_arcs``: (tri index, start x, y, end x, y, angle) of each sector that
    follows a triangle piece of its cell; and the triangles' rank within their cell."""
    r, ax, ay, bx, by, _ = tris
    count = np.bincount(r, minlength=m)
    start = np.cumsum(count) - count
    rank = np.arange(len(r)) - start[r]
    nxt = np.where(rank + 1 < count[r], np.arange(len(r)) + 1, start[r])
    sx, sy = ax[nxt], ay[nxt]
    tol = 1e-12 * (1 + s)
    i = np.flatnonzero(~((np.abs(bx - sx) <= tol) & (np.abs(by - sy) <= tol)))
    ex, ey, sx, sy = bx[i], by[i], sx[i], sy[i]
    ang = np.array(list(map(math.atan2, (ex * sy - ey * sx).tolist(),
                            (ex * sx + ey * sy).tolist())), dtype=float)
    ang = np.where(ang <= 0.0, ang + TWO_PI, ang)
    return (i, ex, ey, sx, sy, ang), rank, count


def _flat_pieces(p: Rows, s: float):
    """All pieces of all cells in fan order: (row, is_sector, ax, ay, bx, by, tag, angle)."""
    m = len(p.n)
    tris = _chords(_edges(p), s)
    r, ax, ay, bx, by, tag = tris
    if not math.isfinite(s):
        return r, np.zeros(len(r), dtype=bool), ax, ay, bx, by, tag, np.zeros(len(r))
    (i, ex, ey, sx, sy, ang), rank, count = _arcs(tris, m, s)
    full = np.flatnonzero((p.n > 0) & (count == 0))  # no edge inside the disk: the whole disk
    nf = len(full)
    sf = np.full(nf, float(s))
    row = np.concatenate([r, r[i], full])
    sub = np.concatenate([2 * rank, 2 * rank[i] + 1, np.zeros(nf, dtype=np.intp)])
    o = np.lexsort((sub, row))
    sec = np.concatenate([np.zeros(len(r), bool), np.ones(len(i) + nf, bool)])

    def cat(*xs):
        return np.concatenate(xs)[o]

    return (row[o], sec[o], cat(ax, ex, sf), cat(ay, ey, np.zeros(nf)), cat(bx, sx, sf),
            cat(by, sy, np.zeros(nf)), cat(tag, np.full(len(i) + nf, EDGE_FREE)),
            cat(np.zeros(len(r)), ang, np.full(nf, TWO_PI)))


def _split(values: list, row: np.ndarray, m: int) -> list[tuple]:
    """values (grouped by row, in order) as one tuple per row."""
    ends = np.cumsum(np.bincount(row, minlength=m)).tolist()
    return [tuple(values[a:b]) for a, b in zip([0, *ends[:-1]], ends, strict=True)]


def _polygons(p: Rows):
    """Each row's polygon (tuple of points) and edge tags, as Python numbers."""
    r, k = np.nonzero(p.valid())
    m, v = len(p.n), p.v[r, k]
    pts = list(zip(v[:, 0].tolist(), v[:, 1].tolist(), strict=True))
    return _split(pts, r, m), _split(v[:, 2].astype(np.int64).tolist(), r, m)


def _pieces(flat, m: int) -> list[tuple[Piece, ...]]:
    row, sec, ax, ay, bx, by, tag, ang = flat
    kinds = ["sec" if x else "tri" for x in sec.tolist()]
    a = zip(ax.tolist(), ay.tolist(), strict=True)
    b = zip(bx.tolist(), by.tolist(), strict=True)
    make = partial(tuple.__new__, Piece)  # Piece._make without its length check
    pcs = list(map(make, zip(kinds, a, b, tag.tolist(), ang.tolist(), strict=True)))
    return _split(pcs, row, m)


def _neighbours(flat, m: int) -> list[tuple[int, ...]]:
    """``voronoi._neighbours``: tags of the triangle pieces longer than LENGTH_TOL, sorted."""
    row, sec, ax, ay, bx, by, tag, _ = flat
    i = np.flatnonzero(~sec & (tag >= 0))
    i = i[_hypot(bx[i] - ax[i], by[i] - ay[i]) > LENGTH_TOL]
    i = i[np.lexsort((tag[i], row[i]))]
    first = np.ones(len(i), dtype=bool)  # drop repeats of (row, tag)
    first[1:] = (row[i][1:] != row[i][:-1]) | (tag[i][1:] != tag[i][:-1])
    i = i[first]
    return _split(tag[i].tolist(), row[i], m)


def _uniform_sums(flat, m: int, s: float):
    """``density.uniform_moments``' mass and first moment of every row, summed in fan order."""
    row, sec, ax, ay, bx, by, _, ang = flat
    area = 0.5 * (ax * by - ay * bx)
    parts = [area.copy(), area * (ax + bx) / 3.0, area * (ay + by) / 3.0]
    s3 = s**3
    for q in np.flatnonzero(sec).tolist():
        a0 = math.atan2(float(ay[q]), float(ax[q]))
        a1 = a0 + float(ang[q])
        parts[0][q] = 0.5 * s * s * float(ang[q])
        parts[1][q] = s3 / 3.0 * (math.sin(a1) - math.sin(a0))
        parts[2][q] = -s3 / 3.0 * (math.cos(a1) - math.cos(a0))
    count = np.bincount(row, minlength=m)
    col = np.arange(len(row)) - (np.cumsum(count) - count)[row] + 1
    out = []
    for v in parts:  # mass = 0.0; mass += each piece: a sequential sum (cumsum), not pairwise
        grid = np.zeros((m, int(count.max(initial=0)) + 1))
        grid[row, col] = v
        out.append(np.cumsum(grid, axis=1)[np.arange(m), count])
    return out


def _outlines(flat, m: int, centers: np.ndarray, s: float, step: float) -> list[tuple]:
    """``voronoi.outline`` of every row: a triangle piece gives its first vertex, a sector n
    points a0 + angle·t/n (t < n, n = max(1, ceil(angle / step))) on the circle."""
    row, sec, ax, ay, _, _, _, ang = flat
    n = np.where(sec, np.maximum(1.0, np.ceil(ang / step)), 1.0).astype(np.intp)
    q = np.repeat(np.arange(len(row)), n)  # the piece of each outline point
    t = np.arange(len(q)) - (np.cumsum(n) - n)[q]
    x, y = ax[q], ay[q]
    arc = np.flatnonzero(sec[q])
    if len(arc):
        qa = q[arc]
        a0 = np.array(list(map(math.atan2, ay[qa].tolist(), ax[qa].tolist())), dtype=float)
        th = (a0 + ang[qa] * t[arc] / n[qa]).tolist()
        x[arc] = s * np.array(list(map(math.cos, th)), dtype=float)
        y[arc] = s * np.array(list(map(math.sin, th)), dtype=float)
    x, y = centers[row[q], 0] + x, centers[row[q], 1] + y
    return _split(list(zip(x.tolist(), y.tolist(), strict=True)), row[q], m)


def known_pairs(centers: list, known: list[list]):
    """(owner, other id, qx, qy, d) of cell i knowing each (id, position) of ``known[i]``, with
    the numbers ``voronoi._candidates`` makes: q − p_i and math.hypot of it."""
    owner = np.repeat(np.arange(len(known)), [len(k) for k in known])
    other = np.array([j for k in known for j, _ in k], dtype=np.int64)
    q = np.array([p for k in known for _, p in k], dtype=float).reshape(-1, 2)
    c = np.asarray(centers, dtype=float).reshape(-1, 2)[owner]
    qx, qy = q[:, 0] - c[:, 0], q[:, 1] - c[:, 1]
    return owner, other, qx, qy, _hypot(qx, qy)


class _Bodies:
    """The (polygon, tags, pieces) of the batch's deferred cells, one row at a time."""

    def __init__(self, rows: Rows, flat) -> None:
        self.rows, self.flat = rows, flat
        ends = np.cumsum(np.bincount(flat[0], minlength=len(rows.n)))
        self.bounds = np.stack([ends - np.bincount(flat[0], minlength=len(rows.n)), ends], 1)

    def body(self, i: int):
        a, b = self.bounds[i].tolist()
        one = (np.zeros(b - a, dtype=np.intp), *(x[a:b] for x in self.flat[1:]))
        polys, tags = _polygons(self.rows.take([i]))
        return polys[0], tags[0], _pieces(one, 1)[0]


def limited_cells(centers: list, radius: float, rects: list, pairs, safety: float = 0.0,
                  arc_step: float = 2.0 * math.pi / 64, deferred: bool = False):
    """(cells, uniform centroids, outlines): for each i, ``voronoi.limited_cell(centers[i],
    radius, known_i, rects[i], safety)``, ``density.centroid(cell, uniform_moments(...))`` and
    ``voronoi.outline(cell, arc_step)`` (as a tuple).

    ``pairs``: ``known_pairs(centers, known)``, or the same arrays from elsewhere (e.g. the
    radio model's k-d tree pairs, ``common.geometry.pairs``).  ``deferred``: the cells make
    their polygon, tags and pieces when first read (``cell.Cell.deferred``).
    """
    m = len(centers)
    arr = np.asarray(centers, dtype=float).reshape(m, 2)
    rows, used = cao_rows(arr, radius, rects, pairs, safety)
    flat = _flat_pieces(rows, radius)
    nbrs, used = _neighbours(flat, m), used.tolist()
    if deferred:
        body = _Bodies(rows, flat).body
        cells = [Cell.deferred(c, radius, nb, u, partial(body, i))
                 for i, (c, nb, u) in enumerate(zip(centers, nbrs, used, strict=True))]
    else:
        polys, tags = _polygons(rows)
        cells = list(map(Cell, centers, [radius] * m, polys, tags, _pieces(flat, m), nbrs, used))
    mass, mx, my = _uniform_sums(flat, m, radius)
    pos = mass > 0.0
    cx = np.where(pos, arr[:, 0] + mx / np.where(pos, mass, 1.0), arr[:, 0])
    cy = np.where(pos, arr[:, 1] + my / np.where(pos, mass, 1.0), arr[:, 1])
    cents = [c if not ok else xy for c, ok, xy in zip(
        centers, pos.tolist(), zip(cx.tolist(), cy.tolist(), strict=True), strict=True)]
    return cells, cents, _outlines(flat, m, arr, radius, arc_step)
