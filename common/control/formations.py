"""Targets' formations: the initial layout of the aerial robots, and the field checks.

Reference: Tardós et al., Sensors 2018, Sec. 5 (a 3x4 rectangular formation: grid) and Sec. 6
(ten quadrotors in a triangle: triangle); points (absolute positions) is our addition.  The
conventions where the paper is silent (target ids, row order, the triangle's orientation) are
listed in ``common.control.trajectories``, the public module that re-exports these names.

The ``check_*`` functions raise ``ValueError("<name> must <rule>, got <value>")``; the motions'
checks (``trajectories.validate``) use them too.  Standard library only.
"""

import math
import operator
from dataclasses import dataclass
from typing import NoReturn

from covtrack.common.types import Point

FORMATION_KINDS = ("grid", "triangle", "points")


@dataclass(frozen=True, slots=True)
class Formation:
    kind: str  # "grid" | "triangle" | "points"
    rows: int = 3  # grid: rows along y; triangle: number of rows (1, 2, ..., rows targets)
    cols: int = 4  # grid: columns along x
    spacing_m: float = 1.0  # grid and triangle: distance between neighbours [m]
    center: tuple[float, float] = (0.0, 0.0)  # centroid of the initial points [m]
    points: tuple[tuple[float, float], ...] = ()  # kind == "points": absolute positions [m]


def count(f: Formation) -> int:
    """Number of targets M of the formation."""
    if f.kind == "grid":
        return f.rows * f.cols
    if f.kind == "triangle":
        return f.rows * (f.rows + 1) // 2
    if f.kind == "points":
        return len(f.points)
    raise ValueError(f"formation.kind must be one of {FORMATION_KINDS}, got {f.kind!r}")


def initial_positions(f: Formation) -> list[Point]:
    """The formation's own points, in target id order 0..M-1 (conventions: ``trajectories``)."""
    check_formation(f)
    if f.kind == "grid":
        return _grid(f)
    if f.kind == "triangle":
        return _triangle(f)
    return [(float(x), float(y)) for x, y in f.points]


def formation_center(f: Formation) -> Point:
    """``center`` for grid and triangle; the mean of the points for ``points``."""
    if f.kind != "points":
        return (float(f.center[0]), float(f.center[1]))
    n = len(f.points)
    return (sum(p[0] for p in f.points) / n, sum(p[1] for p in f.points) / n)


def _grid(f: Formation) -> list[Point]:
    cx, cy = f.center
    x0 = (f.cols - 1) / 2
    y0 = (f.rows - 1) / 2
    d = f.spacing_m
    return [(cx + (c - x0) * d, cy + (r - y0) * d) for r in range(f.rows) for c in range(f.cols)]


def _triangle(f: Formation) -> list[Point]:
    # Row i (0 = apex) sits i*h below the apex; the points' mean y is 2(n-1)h/3 below the apex.
    cx, cy = f.center
    h = f.spacing_m * math.sqrt(3.0) / 2.0
    top = 2.0 * (f.rows - 1) / 3.0
    d = f.spacing_m
    return [(cx + (j - i / 2) * d, cy + (top - i) * h) for i in range(f.rows) for j in range(i + 1)]


def fail(name: str, must: str, value: object, note: str = "") -> NoReturn:
    raise ValueError(f"{name} must {must}, got {value!r}{note}")


def check_formation(f: Formation) -> None:
    if f.kind not in FORMATION_KINDS:
        fail("formation.kind", f"be one of {FORMATION_KINDS}", f.kind)
    check_pair("formation.center", f.center)
    if f.kind == "points":
        check_points("formation.points", f.points, 1)
        return
    if len(f.points) > 0:
        fail("formation.points", "be empty unless kind is 'points'", f.points)
    check_int("formation.rows", f.rows, 1)
    if f.kind == "grid":
        check_int("formation.cols", f.cols, 1)
    check_positive("formation.spacing_m", f.spacing_m)


def check_number(name: str, value: object) -> None:
    if isinstance(value, bool) or not isinstance(value, int | float):
        fail(name, "be a number", value)
    if not math.isfinite(value):
        fail(name, "be finite", value)


def check_positive(name: str, value: float) -> None:
    check_number(name, value)
    if value <= 0:
        fail(name, "be > 0", value)


def check_pair(name: str, value: object) -> None:
    if not isinstance(value, tuple | list) or len(value) != 2:
        fail(name, "be a pair (x, y)", value)
    check_number(f"{name}[0]", value[0])
    check_number(f"{name}[1]", value[1])


def check_points(name: str, value: object, least: int) -> None:
    if not isinstance(value, tuple | list) or len(value) < least:
        fail(name, f"hold at least {least} (x, y) point(s)", value)
    for j, p in enumerate(value):
        check_pair(f"{name}[{j}]", p)


def check_int(name: str, value: object, low: int, high: int | None = None) -> int:
    try:
        i = operator.index(value)
    except TypeError:
        i = None
    if i is None or isinstance(value, bool) or i < low or (high is not None and i > high):
        fail(name, f"be an integer >= {low}" + ("" if high is None else f" and <= {high}"), value)
    return i
