"""Tracking strategies (paper Sec. 4): fictitious boundaries and importance functions.

Fictitious boundaries (Algorithm 4): Q(k) = the smallest axis-aligned rectangle holding every agent
and target position.  Only *boundary agents* — those whose sensing disk B(p_i, s) is not inside
Q(k) — need Q: for the others B(p_i, s) ∩ Q = B(p_i, s), so their coverage region cannot change.
Importance functions (Algorithm 3): the density is centred on the targets
(``common.geometry.density``) and Q is the fixed working area.  ``static`` is plain coverage of a
fixed area with constant density.

Limited communication (paper Sec. 3.3): the r-limited Delaunay graph needs r >= 2s; if r < 2s the
sensing radius is reduced to r/2.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from covtrack.common.types import Point

Rect = tuple[float, float, float, float]

METHODS = ("boundaries", "importance", "static")
# who tells the agents Q(k) and the targets: the supervisor, or the robots themselves over the
# tree (common.control.knowledge)
INFORMATION = ("service", "network")


def bounding_rect(points: Iterable[Point]) -> Rect:
    """(xmin, xmax, ymin, ymax) of the points (paper Algorithm 4, lines 2–6)."""
    pts = list(points)
    xs = [p[0] for p in pts]
    ys = [p[1] for p in pts]
    return (min(xs), max(xs), min(ys), max(ys))


def disk_inside(p: Point, s: float, rect: Rect) -> bool:
    """Is B(p, s) inside rect?"""
    x0, x1, y0, y1 = rect
    return x0 <= p[0] - s and p[0] + s <= x1 and y0 <= p[1] - s and p[1] + s <= y1


def boundary_agents(positions: Mapping[int, Point], s: float, rect: Rect) -> list[int]:
    """Ids of the agents whose sensing disk is not inside rect (sorted)."""
    return sorted(i for i, p in positions.items() if not disk_inside(p, s, rect))


def effective_sensing_radius(s: float, r: float) -> tuple[float, bool]:
    """(s used, reduced?) — s is reduced to r/2 when r < 2s."""
    if r < 2.0 * s:
        return 0.5 * r, True
    return s, False
