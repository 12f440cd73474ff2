"""Half-plane clipping of a convex polygon with tagged edges (Sutherland–Hodgman).

Used by ``common.geometry.voronoi`` for Cao & Hadjicostis' loop: a cell starts as Q (or a box
around B(p_i, s)) and each neighbour's bisector clips it; every edge keeps the tag of what made it
(an agent id, or the area).  After each clip, zero-length edges are dropped (``dedupe``).  A loop
of clips passes ``clean`` along: a polygon known to have no zero-length edge is not scanned again,
only the edges at the new vertices are.
"""

from __future__ import annotations

from covtrack.common.types import Point

EPS = 1e-12


def rect_polygon(rect: tuple[float, float, float, float], origin: Point) -> list[Point]:
    """CCW polygon of rect = (xmin, xmax, ymin, ymax), relative to origin."""
    x0, x1, y0, y1 = rect
    ox, oy = origin
    return [(x0 - ox, y0 - oy), (x1 - ox, y0 - oy), (x1 - ox, y1 - oy), (x0 - ox, y1 - oy)]


def clip(poly: list[Point], tags: list[int], nx: float, ny: float, c: float, tag: int):
    """Clip a convex CCW polygon by the half-plane nx*x + ny*y <= c (Sutherland–Hodgman).

    Returns the new (polygon, tags); the edge along the clipping line gets ``tag``.
    """
    if not poly:
        return [], []
    out, out_tags, _ = clip_clean(poly, tags, nx, ny, c, tag, False)
    return (list(out), list(out_tags)) if out is poly else (out, out_tags)


def clip_clean(poly, tags, nx, ny, c, tag, clean):
    """``clip`` of a non-empty polygon, for a loop of clips: (polygon, tags, clean).

    ``clean`` (in and out): the polygon is known to have no zero-length edge, so a half-plane
    that holds it all returns the same lists (``dedupe`` would return equal copies).
    """
    tol = EPS * (1.0 + abs(c))
    d = [nx * x + ny * y - c for x, y in poly]
    if max(d) <= tol:  # the half-plane holds the whole polygon (what the loop would return)
        return (poly, tags, True) if clean else dedupe(poly, tags)
    out: list[Point] = []
    out_tags: list[int] = []
    cuts: list[int] = []  # where the new vertices are in out
    m = len(poly)
    for k in range(m):
        da = d[k]
        kb = k + 1 if k + 1 < m else 0
        db = d[kb]
        if da <= tol:
            a = poly[k]
            out.append(a)
            out_tags.append(tags[k])
            if db > tol:
                b, u = poly[kb], da / (da - db)
                cuts.append(len(out))
                out.append((a[0] + u * (b[0] - a[0]), a[1] + u * (b[1] - a[1])))
                out_tags.append(tag)
        elif db <= tol:
            a, b, u = poly[k], poly[kb], da / (da - db)
            cuts.append(len(out))
            out.append((a[0] + u * (b[0] - a[0]), a[1] + u * (b[1] - a[1])))
            out_tags.append(tags[k])
    if clean and len(out) >= 3 and not short_edge_at(out, cuts):
        return out, out_tags, True
    return dedupe(out, out_tags)


def short_edge_at(poly: list[Point], at: list[int]) -> bool:
    """Whether an edge ending or starting at one of the vertices ``at`` has zero length.

    After clipping a polygon without zero-length edges, only edges at the new vertices can
    have one (the others join vertices that were consecutive before).
    """
    n, eps = len(poly), EPS
    for i in at:
        a, b, c = poly[i - 1], poly[i], poly[i + 1 if i + 1 < n else 0]
        if abs(a[0] - b[0]) <= eps and abs(a[1] - b[1]) <= eps:
            return True
        if abs(b[0] - c[0]) <= eps and abs(b[1] - c[1]) <= eps:
            return True
    return False


def dedupe(poly: list[Point], tags: list[int]):
    """Drop zero-length edges (a vertex equal to its successor): (polygon, tags, clean).

    ``clean``: nothing was dropped, so the result has no zero-length edge.
    """
    if len(poly) < 2:
        return poly, tags, False
    eps = EPS
    drop = [abs(a[0] - b[0]) <= eps and abs(a[1] - b[1]) <= eps
            for a, b in zip(poly, poly[1:] + poly[:1], strict=True)]
    if not any(drop):
        return (poly, tags, True) if len(poly) >= 3 else ([], [], False)
    keep_p = [a for a, x in zip(poly, drop, strict=True) if not x]
    if len(keep_p) < 3:
        return [], [], False
    return keep_p, [t for t, x in zip(tags, drop, strict=True) if not x], False
