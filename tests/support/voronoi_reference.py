"""Test-only reference: ``common.geometry.voronoi`` as it was before its clipping was optimised.

The straightforward Sutherland–Hodgman loop, ``_dedupe`` after every clip and R recomputed before
every candidate (Cao & Hadjicostis' criterion), kept verbatim so that ``tests/test_voronoi.py``
can require the optimised module to give bit-identical cells, neighbour sets and areas.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from covtrack.common.types import Point

EDGE_AREA = -1
EDGE_FREE = -2
_EPS = 1e-12
LENGTH_TOL = 1e-9  # a bisector edge shorter than this (m) does not make a Voronoi neighbour



@dataclass(frozen=True, slots=True)
class Piece:
    """One fan piece of W_i, relative to p_i: a triangle (0, a, b) or a sector of the disk."""

    kind: str  # "tri" | "sec"
    a: Point  # tri: first vertex; sec: start point on the circle
    b: Point  # tri: second vertex; sec: end point on the circle
    tag: int  # tri: edge tag; sec: EDGE_FREE
    angle: float = 0.0  # sec: counter-clockwise opening angle in (0, 2π]


@dataclass(frozen=True, slots=True)
class Cell:
    """The limited Voronoi cell of one agent."""

    center: Point  # p_i (absolute)
    radius: float  # sensing radius s (math.inf: no disk)
    polygon: tuple[Point, ...]  # V_i ∩ Q (or ∩ free box), CCW, relative to p_i
    tags: tuple[int, ...]  # tags[k] belongs to edge polygon[k] -> polygon[k+1]
    pieces: tuple[Piece, ...]  # fan of W_i = polygon ∩ B(0, s)
    neighbours: tuple[int, ...]  # Voronoi neighbours whose bisector bounds W_i
    candidates_used: int  # how many known agents Cao's criterion examined


def rect_polygon(rect: tuple[float, float, float, float], origin: Point) -> list[Point]:
    """CCW polygon of rect = (xmin, xmax, ymin, ymax), relative to origin."""
    x0, x1, y0, y1 = rect
    ox, oy = origin
    return [(x0 - ox, y0 - oy), (x1 - ox, y0 - oy), (x1 - ox, y1 - oy), (x0 - ox, y1 - oy)]


def clip(poly: list[Point], tags: list[int], nx: float, ny: float, c: float, tag: int):
    """Clip a convex CCW polygon by the half-plane nx*x + ny*y <= c (Sutherland–Hodgman).

    Returns the new (polygon, tags); the edge along the clipping line gets ``tag``.
    """
    out: list[Point] = []
    out_tags: list[int] = []
    m = len(poly)
    if m == 0:
        return out, out_tags
    tol = _EPS * (1.0 + abs(c))
    d = [nx * x + ny * y - c for x, y in poly]
    if max(d) <= tol:  # the half-plane holds the whole polygon (what the loop would return)
        return _dedupe(list(poly), list(tags))
    for k in range(m):
        a, da, t = poly[k], d[k], tags[k]
        kb = (k + 1) % m
        b, db = poly[kb], d[kb]
        a_in, b_in = da <= tol, db <= tol
        if a_in:
            out.append(a)
            out_tags.append(t)
            if not b_in:
                out.append(_cut(a, b, da, db))
                out_tags.append(tag)
        elif b_in:
            out.append(_cut(a, b, da, db))
            out_tags.append(t)
    return _dedupe(out, out_tags)


def _cut(a: Point, b: Point, da: float, db: float) -> Point:
    u = da / (da - db)
    return (a[0] + u * (b[0] - a[0]), a[1] + u * (b[1] - a[1]))


def _dedupe(poly: list[Point], tags: list[int]):
    """Drop zero-length edges (a vertex equal to its successor)."""
    if len(poly) < 2:
        return poly, tags
    keep_p: list[Point] = []
    keep_t: list[int] = []
    m = len(poly)
    for k in range(m):
        a, b = poly[k], poly[(k + 1) % m]
        if abs(a[0] - b[0]) <= _EPS and abs(a[1] - b[1]) <= _EPS:
            continue
        keep_p.append(a)
        keep_t.append(tags[k])
    if len(keep_p) < 3:
        return [], []
    return keep_p, keep_t


def _reach(poly: list[Point], s: float) -> float:
    """R = largest distance from p_i (origin) to a point of poly ∩ B(0, s)."""
    if not poly:
        return 0.0
    far = math.sqrt(max(x * x + y * y for x, y in poly))
    return min(s, far)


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
    """
    cx, cy = center
    if rect is not None:
        poly, tags = rect_polygon(rect, center), [EDGE_AREA] * 4
    elif math.isfinite(radius):
        h = radius * 1.000001
        poly, tags = [(-h, -h), (h, -h), (h, h), (-h, h)], [EDGE_FREE] * 4
    else:
        raise ValueError("limited_cell: an infinite radius needs a bounding rectangle")
    cands = sorted(
        (math.hypot(q[0] - cx, q[1] - cy), j, q[0] - cx, q[1] - cy) for j, q in known
    )
    used = 0
    offsets: dict[int, float] = {}
    for d, j, qx, qy in cands:
        if d > 2.0 * (_reach(poly, radius) + safety):
            break
        used += 1
        if d <= _EPS:
            continue  # a coincident agent has no bisector (scenarios reject this at load)
        # the origin stays in the cell even if r_saf > d/2 (the cell then touches p_i)
        offsets[j] = max(0.5 * d - safety, 0.0)
        poly, tags = clip(poly, tags, qx / d, qy / d, offsets[j], j)
        if not poly:
            break
    pieces = fan(poly, tags, radius, offsets)
    return Cell(center, radius, tuple(poly), tuple(tags), pieces, _neighbours(pieces), used)


def _neighbours(pieces: tuple[Piece, ...]) -> tuple[int, ...]:
    ids = set()
    for pc in pieces:
        if pc.kind == "tri" and pc.tag >= 0:
            if math.hypot(pc.b[0] - pc.a[0], pc.b[1] - pc.a[1]) > LENGTH_TOL:
                ids.add(pc.tag)
    return tuple(sorted(ids))


def _chord(a: Point, b: Point, s: float, h: float | None = None) -> tuple[float, float] | None:
    """Parameter interval [u0, u1] ⊂ [0, 1] of segment a→b inside the disk |x| <= s.

    ``h`` is the distance from the origin to the line through a and b (the foot of the
    perpendicular if not given); the half-width is sqrt((s − h)(s + h)) / |b − a|.  A chord near
    tangency is ill-conditioned (length ~ sqrt(2 s (s − h))): with h from the rounded vertices a
    tangent bisector (d = 2s exactly) got a spurious ~1e-8·s chord, so lattices spaced 2s apart
    had spurious and one-sided Voronoi neighbours.  Bisector edges therefore pass their exact
    offset d/2 − r_saf, the same number for both agents of a pair.
    """
    ex, ey = b[0] - a[0], b[1] - a[1]
    qa = ex * ex + ey * ey
    if qa <= _EPS * _EPS:
        return None
    t = -(a[0] * ex + a[1] * ey) / qa
    if h is None:
        h = math.hypot(a[0] + t * ex, a[1] + t * ey)
    gap = (s - h) * (s + h)
    if gap <= 0.0:
        return None
    root = math.sqrt(gap / qa)
    u0 = max(0.0, t - root)
    u1 = min(1.0, t + root)
    if u1 <= u0:
        return None
    return u0, u1


def fan(
    poly: list[Point], tags: list[int], s: float, offsets: dict[int, float] | None = None
) -> tuple[Piece, ...]:
    """Decompose poly ∩ B(0, s) into triangles (0, a, b) and sectors, counter-clockwise.

    ``offsets``: {tag: distance from the origin to that edge's line}, where known exactly.
    """
    if not poly:
        return ()
    if not math.isfinite(s):
        m = len(poly)
        return tuple(Piece("tri", poly[k], poly[(k + 1) % m], tags[k]) for k in range(m))
    tris: list[Piece] = []
    m = len(poly)
    for k in range(m):
        a, b = poly[k], poly[(k + 1) % m]
        span = _chord(a, b, s, offsets.get(tags[k]) if offsets else None)
        if span is None:
            continue
        u0, u1 = span
        ex, ey = b[0] - a[0], b[1] - a[1]
        pa = (a[0] + u0 * ex, a[1] + u0 * ey)
        pb = (a[0] + u1 * ex, a[1] + u1 * ey)
        tris.append(Piece("tri", pa, pb, tags[k]))
    if not tris:
        return (Piece("sec", (s, 0.0), (s, 0.0), EDGE_FREE, 2.0 * math.pi),)
    return _with_arcs(tris, s)


def _with_arcs(tris: list[Piece], s: float) -> tuple[Piece, ...]:
    """Insert the circular sectors between consecutive triangle pieces that leave the disk."""
    out: list[Piece] = []
    n = len(tris)
    for k in range(n):
        cur, nxt = tris[k], tris[(k + 1) % n]
        out.append(cur)
        e, st = cur.b, nxt.a
        if abs(e[0] - st[0]) <= 1e-12 * (1 + s) and abs(e[1] - st[1]) <= 1e-12 * (1 + s):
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
    for pc in cell.pieces:
        if pc.kind == "tri":
            pts.append((cx + pc.a[0], cy + pc.a[1]))
            continue
        n = max(1, math.ceil(pc.angle / arc_step_rad))
        a0 = math.atan2(pc.a[1], pc.a[0])
        r = cell.radius
        pts.extend(
            (cx + r * math.cos(a0 + pc.angle * t / n), cy + r * math.sin(a0 + pc.angle * t / n))
            for t in range(n)
        )
    return pts


def polygon_area(poly: tuple[Point, ...] | list[Point]) -> float:
    """Shoelace area of a CCW polygon (paper Eq. 11)."""
    m = len(poly)
    acc = 0.0
    for k in range(m):
        x0, y0 = poly[k]
        x1, y1 = poly[(k + 1) % m]
        acc += x0 * y1 - x1 * y0
    return 0.5 * acc
