"""Limited Voronoi cells and Cao & Hadjicostis' neighbour criterion.

Algorithm (paper Sec. 3.1, "Static Deployment", and Cao & Hadjicostis, tech. report 2002):
agent i adds the agents it knows nearest-first; each one clips the current cell E_i by the
bisector half-plane; it stops as soon as the next candidate is farther than 2R, where R is the
largest distance from p_i to a point of the current cell E_i ∩ B(p_i, s).  No agent farther than
2R can cut the cell, because its bisector lies farther than R from p_i.

The coverage region is W_i = V_i ∩ B(p_i, s) ∩ Q (paper Sec. 3.2, Algorithm 2 line 2).  The polygon
part V_i ∩ Q is clipped exactly (Sutherland–Hodgman on a convex polygon, each edge tagged with the
agent whose bisector made it); the disk is kept exact: W_i is decomposed into a *fan* around p_i of
triangles (polygon edges inside the disk) and circular sectors (arcs), so areas, centroids and
moments are closed-form (see ``common.geometry.density``).  No polygonal approximation of the disk
is used except to draw the outline (``outline``).

Safety radius (paper Sec. 7): each bisector is moved towards p_i by r_saf; the stopping test then
becomes d > 2(R + r_saf).

All coordinates inside a cell are relative to p_i (better conditioning); ``outline`` returns
absolute coordinates.  Edge tags: agent ids ≥ 0, ``EDGE_AREA`` for the area / rectangle Q, and
``EDGE_FREE`` for the box that bounds the disk when no Q is given.
"""

from __future__ import annotations

import math

from covtrack.common.geometry.cell import Cell, Piece
from covtrack.common.geometry.clipping import EPS as _EPS
from covtrack.common.geometry.clipping import clip, clip_clean, rect_polygon
from covtrack.common.types import Point

__all__ = ["EDGE_AREA", "EDGE_FREE", "LENGTH_TOL", "Cell", "Piece", "clip", "fan",
           "limited_cell", "outline", "polygon_area", "rect_polygon"]

EDGE_AREA = -1
EDGE_FREE = -2
LENGTH_TOL = 1e-9  # a bisector edge shorter than this (m) does not make a Voronoi neighbour
_STOP_SLACK = 1.0 + 1e-9  # R may grow by rounding (cut points ~1 ulp past a vertex), not more


def _reach(poly: list[Point], s: float) -> float:
    """R = largest distance from p_i (origin) to a point of poly ∩ B(0, s)."""
    if not poly:
        return 0.0
    far = math.sqrt(max([x * x + y * y for x, y in poly]))
    return min(s, far)


def _start(center: Point, radius: float, rect):
    """The polygon Cao's criterion starts from: Q, or a box just around B(p_i, s)."""
    if rect is not None:
        return rect_polygon(rect, center), [EDGE_AREA] * 4
    if math.isfinite(radius):
        h = radius * 1.000001
        return [(-h, -h), (h, -h), (h, h), (-h, h)], [EDGE_FREE] * 4
    raise ValueError("limited_cell: an infinite radius needs a bounding rectangle")


def limited_cell(
    center: Point,
    radius: float,
    known: list[tuple[int, Point]],
    rect: tuple[float, float, float, float] | None = None,
    safety: float = 0.0,
) -> Cell:
    """W_i for the agent at ``center`` from the agents it knows, with Cao's criterion.

    ``known``: (id, position) of other agents (any order; sorted here by distance, then id).
    ``rect``: Q = (xmin, xmax, ymin, ymax) or None (then only the disk bounds the cell).
    ``radius`` may be math.inf (full Voronoi cell inside rect; rect is then required).
    Only candidates near the first stopping distance 2(R + r_saf) are sorted: R never grows (up
    to rounding, which ``_STOP_SLACK`` covers; the loop still stops exactly as the full sort).
    """
    poly, tags = _start(center, radius, rect)
    stop = 2.0 * (_reach(poly, radius) + safety)
    used, offsets, clean = 0, {}, False
    for d, j, qx, qy in _candidates(center, known, stop * _STOP_SLACK):
        if d > stop:
            break
        used += 1
        if d <= _EPS:
            continue  # a coincident agent has no bisector (scenarios reject this at load)
        # the origin stays in the cell even if r_saf > d/2 (the cell then touches p_i)
        offsets[j] = max(0.5 * d - safety, 0.0)
        prev = poly
        poly, tags, clean = clip_clean(poly, tags, qx / d, qy / d, offsets[j], j, clean)
        if not poly:
            break
        if poly is not prev:
            stop = 2.0 * (_reach(poly, radius) + safety)
    pieces = fan(poly, tags, radius, offsets)
    return Cell(center, radius, tuple(poly), tuple(tags), pieces, _neighbours(pieces), used)


def _candidates(center: Point, known, stop: float) -> list[tuple[float, int, float, float]]:
    """(distance, id, relative x, relative y) of the known agents within ``stop``, sorted."""
    cx, cy = center
    hyp = math.hypot
    out = []
    for j, q in known:
        qx, qy = q[0] - cx, q[1] - cy
        d = hyp(qx, qy)
        if not d > stop:  # NaN stays, as in a full sort
            out.append((d, j, qx, qy))
    out.sort()
    return out


def _neighbours(pieces: tuple[Piece, ...]) -> tuple[int, ...]:
    hyp = math.hypot
    ids = {pc.tag for pc in pieces if pc.kind == "tri" and pc.tag >= 0
           and hyp(pc.b[0] - pc.a[0], pc.b[1] - pc.a[1]) > LENGTH_TOL}
    return tuple(sorted(ids))


def fan(
    poly: list[Point], tags: list[int], s: float, offsets: dict[int, float] | None = None
) -> tuple[Piece, ...]:
    """Decompose poly ∩ B(0, s) into triangles (0, a, b) and sectors, counter-clockwise.

    ``offsets``: {tag: distance from the origin to that edge's line}, where known exactly.
    Each edge a→b keeps its chord [u0, u1] ⊂ [0, 1] inside the disk: with h the distance from
    the origin to its line, the half-width is sqrt((s − h)(s + h)) / |b − a| around the foot of
    the perpendicular.  A chord near tangency is ill-conditioned (length ~ sqrt(2 s (s − h))):
    with h from the rounded vertices a tangent bisector (d = 2s exactly) got a spurious ~1e-8·s
    chord, so lattices spaced 2s apart had spurious and one-sided Voronoi neighbours.  Bisector
    edges therefore use their exact offset d/2 − r_saf, the same number for both agents of a pair.
    """
    if not poly:
        return ()
    m = len(poly)
    ends = poly[1:] + poly[:1]
    if not math.isfinite(s):
        return tuple(Piece("tri", poly[k], ends[k], tags[k]) for k in range(m))
    get = offsets.get if offsets else _no_offset
    tris: list[Piece] = []
    eps2, hyp, sqrt = _EPS * _EPS, math.hypot, math.sqrt
    for a, b, tag in zip(poly, ends, tags, strict=True):
        ax, ay = a
        ex, ey = b[0] - ax, b[1] - ay
        qa = ex * ex + ey * ey
        if qa <= eps2:
            continue
        t = -(ax * ex + ay * ey) / qa
        h = get(tag)
        if h is None:
            h = hyp(ax + t * ex, ay + t * ey)
        gap = (s - h) * (s + h)
        if gap <= 0.0:
            continue
        root = sqrt(gap / qa)
        u0, u1 = t - root, t + root
        u0, u1 = u0 if u0 > 0.0 else 0.0, u1 if u1 < 1.0 else 1.0  # max(0, .), min(1, .)
        if u1 <= u0:
            continue
        tris.append(Piece("tri", (ax + u0 * ex, ay + u0 * ey), (ax + u1 * ex, ay + u1 * ey), tag))
    if not tris:
        return (Piece("sec", (s, 0.0), (s, 0.0), EDGE_FREE, 2.0 * math.pi),)
    return _with_arcs(tris, s)


def _no_offset(tag: int) -> None:
    return None


def _with_arcs(tris: list[Piece], s: float) -> tuple[Piece, ...]:
    """Insert the circular sectors between consecutive triangle pieces that leave the disk."""
    out: list[Piece] = []
    tol = 1e-12 * (1 + s)
    for cur, nxt in zip(tris, tris[1:] + tris[:1], strict=True):
        out.append(cur)
        e, st = cur.b, nxt.a
        if abs(e[0] - st[0]) <= tol and abs(e[1] - st[1]) <= tol:
            continue
        ang = math.atan2(e[0] * st[1] - e[1] * st[0], e[0] * st[0] + e[1] * st[1])
        if ang <= 0.0:
            ang += 2.0 * math.pi
        out.append(Piece("sec", e, st, EDGE_FREE, ang))
    return tuple(out)


def outline(cell: Cell, arc_step_rad: float = 2.0 * math.pi / 64) -> list[Point]:
    """W_i's boundary as an absolute CCW vertex list (arcs sampled every ``arc_step_rad``)."""
    cx, cy = cell.center
    pts: list[Point] = []
    cos, sin = math.cos, math.sin
    for pc in cell.pieces:
        if pc.kind == "tri":
            pts.append((cx + pc.a[0], cy + pc.a[1]))
            continue
        n = max(1, math.ceil(pc.angle / arc_step_rad))
        a0 = math.atan2(pc.a[1], pc.a[0])
        r, angle = cell.radius, pc.angle
        pts.extend([(cx + r * cos(th), cy + r * sin(th))
                    for th in [a0 + angle * t / n for t in range(n)]])
    return pts


def polygon_area(poly: tuple[Point, ...] | list[Point]) -> float:
    """Shoelace area of a CCW polygon (paper Eq. 10)."""
    m = len(poly)
    acc = 0.0
    for k in range(m):
        x0, y0 = poly[k]
        x1, y1 = poly[(k + 1) % m]
        acc += x0 * y1 - x1 * y0
    return 0.5 * acc
