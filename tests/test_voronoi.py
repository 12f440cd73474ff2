"""Tests for common.geometry.voronoi: Cao's criterion equals scipy's Voronoi, and the cells are
exact.

Reference for the neighbours: ``scipy.spatial.Voronoi`` (Qhull) of the points plus far-away dummy
points (so every ridge between real points is finite), each ridge segment clipped to
B(p_i, s) ∩ Q.  Reference for the regions: shapely, Q ∩ bisector half-planes ∩ a 8192-gon disk.
"""

from __future__ import annotations

import math
from collections import Counter

import numpy as np
import pytest
import shapely
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.spatial import Voronoi
from shapely.geometry import Point as SPoint
from shapely.geometry import Polygon, box

from covtrack.common.geometry.density import centroid, uniform_moments
from covtrack.common.geometry.voronoi import (
    EDGE_AREA,
    LENGTH_TOL,
    clip,
    limited_cell,
    outline,
    polygon_area,
)
from tests.support import voronoi_reference

AMBIGUOUS = (1e-10, 1e-7)  # reference ridge lengths [m] too close to LENGTH_TOL to call
# A bisector within this relative distance of tangency to B(p_i, s) has an ill-conditioned
# clipped length (~ sqrt(2 s · error)): Qhull's 1e-12 vertex error alone makes a 1e-6 m chord.
TANGENT_REL = 1e-9
Rect = tuple[float, float, float, float]


# --------------------------------------------------------------------------- reference


def _segment_in_disk(a, b, c, s) -> tuple[float, float]:
    """Parameter interval of a→b inside the disk B(c, s) (empty: u1 <= u0)."""
    e = b - a
    f = a - c
    qa, qb, qc = e @ e, f @ e, f @ f - s * s
    if qa == 0.0:
        return (0.0, 1.0) if qc <= 0 else (1.0, 0.0)
    disc = qb * qb - qa * qc
    if disc <= 0.0:
        return 1.0, 0.0
    root = math.sqrt(disc)
    return max(0.0, (-qb - root) / qa), min(1.0, (-qb + root) / qa)


def _segment_in_rect(a, b, rect: Rect | None, u0: float, u1: float) -> tuple[float, float]:
    """Liang–Barsky: narrow [u0, u1] to the part of a→b inside rect."""
    if rect is None:
        return u0, u1
    x0, x1, y0, y1 = rect
    e = b - a
    for p, q in ((-e[0], a[0] - x0), (e[0], x1 - a[0]), (-e[1], a[1] - y0), (e[1], y1 - a[1])):
        if p == 0.0:
            if q < 0.0:
                return 1.0, 0.0
        elif p < 0.0:
            u0 = max(u0, q / p)
        else:
            u1 = min(u1, q / p)
    return u0, u1


def reference_ridges(pts: np.ndarray, s: float, rect: Rect | None) -> dict[tuple[int, int], float]:
    """{(i, j): length of the Voronoi ridge of i and j inside B(p_i, s) ∩ Q} from Qhull."""
    n = len(pts)
    c = pts.mean(axis=0)
    far = 50.0 * max(float(np.ptp(pts, axis=0).max()), s, 1.0)
    ring = [(math.cos(t), math.sin(t)) for t in np.linspace(0, 2 * math.pi, 8, endpoint=False)]
    vor = Voronoi(np.vstack([pts, c + far * np.array(ring)]))
    out = {}
    for (i, j), rv in zip(vor.ridge_points, vor.ridge_vertices, strict=True):
        if i >= n or j >= n:
            continue
        assert -1 not in rv, "a ridge between real points must be finite inside the dummies"
        a, b = vor.vertices[rv[0]], vor.vertices[rv[1]]
        u0, u1 = _segment_in_disk(a, b, pts[i], s)
        u0, u1 = _segment_in_rect(a, b, rect, u0, u1)
        length = max(0.0, u1 - u0) * float(np.hypot(*(b - a)))
        out[(min(i, j), max(i, j))] = length
    return out


def compare_with_scipy(pts: np.ndarray, s: float, rect: Rect | None, stats: Counter) -> None:
    ridges = reference_ridges(pts, s, rect)
    n = len(pts)
    known_all = [(j, (float(x), float(y))) for j, (x, y) in enumerate(pts)]
    for i in range(n):
        p = known_all[i][1]
        others = [kj for kj in known_all if kj[0] != i]
        cell = limited_cell(p, s, others, rect)
        near = [(j, q) for j, q in others if math.dist(p, q) <= 2.0 * s]
        assert limited_cell(p, s, near, rect) == cell  # known = agents within r = 2s: same cell
        ours = set(cell.neighbours)
        for j in range(n):
            if j == i:
                continue
            length = ridges.get((min(i, j), max(i, j)), 0.0)
            stats["pairs"] += 1
            tangent = abs(0.5 * math.dist(p, known_all[j][1]) - s) <= TANGENT_REL * s
            if AMBIGUOUS[0] <= length <= AMBIGUOUS[1]:
                stats["skipped_short"] += 1
                continue
            if tangent and length < 1e-3:
                stats["skipped_tangent"] += 1
                continue
            expected = length > LENGTH_TOL
            stats["neighbours"] += expected
            assert (j in ours) == expected, (i, j, length, sorted(ours))


# --------------------------------------------------------------------------- configurations


def _separated(pts: np.ndarray, min_sep: float) -> bool:
    d = np.hypot(*(pts[:, None, :] - pts[None, :, :]).transpose(2, 0, 1))
    return bool((d + np.eye(len(pts)) * 1e9).min() >= min_sep)


@st.composite
def scattered(draw):
    n = draw(st.integers(2, 14))
    size = draw(st.sampled_from([3.0, 10.0, 30.0]))
    xy = st.floats(0.0, size, allow_nan=False, allow_infinity=False)
    pts = np.array(draw(st.lists(st.tuples(xy, xy), min_size=n, max_size=n)))
    assume(_separated(pts, 1e-3 * size))
    return pts, draw(st.floats(0.1, 0.6)) * size


@st.composite
def near_collinear(draw):
    n = draw(st.integers(3, 12))
    length = draw(st.floats(2.0, 20.0))
    ts = sorted(draw(st.lists(st.floats(0.0, length), min_size=n, max_size=n, unique=True)))
    assume(min(np.diff(ts)) > 1e-2)
    jitter = draw(st.sampled_from([0.0, 1e-9, 1e-6, 1e-3]))
    eta = draw(st.lists(st.floats(-1.0, 1.0), min_size=n, max_size=n))
    ang = draw(st.sampled_from([0.0, math.pi / 2, 0.3, 2.0]))
    u, v = np.array([math.cos(ang), math.sin(ang)]), np.array([-math.sin(ang), math.cos(ang)])
    pts = 1.0 + np.array(ts)[:, None] * u + jitter * np.array(eta)[:, None] * v
    return pts, draw(st.floats(0.5, 6.0))


@st.composite
def lattice(draw):
    """Grid points: every cell corner is a degenerate Voronoi vertex (4 co-circular points)."""
    rows, cols = draw(st.integers(1, 4)), draw(st.integers(2, 4))
    h = draw(st.sampled_from([1.0, 2.0, 2.5]))
    pts = np.array([(h * c, h * r) for r in range(rows) for c in range(cols)], dtype=float)
    return pts, draw(st.floats(0.4, 3.0)) * h


@st.composite
def configuration(draw):
    pts, s = draw(st.one_of(scattered(), near_collinear(), lattice()))
    mode = draw(st.sampled_from(["none", "tight", "margin"]))
    if mode == "none":
        return pts, s, None
    margin = 0.0 if mode == "tight" else draw(st.floats(0.0, 1.5)) * s
    lo, hi = pts.min(axis=0) - margin, pts.max(axis=0) + margin
    thin = hi - lo < 1e-3  # a rectangle 1e-9 m thick makes every ridge inside it ambiguous
    lo, hi = lo - thin * 1e-3, hi + thin * 1e-3
    return pts, s, (float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1]))


def test_cao_neighbours_equal_scipy_voronoi():
    """≥ 250 random configurations: scattered, near-collinear, lattice; with and without Q."""
    stats: Counter = Counter()

    @settings(max_examples=250, deadline=None, derandomize=True, database=None)
    @given(configuration())
    def check(cfg):
        pts, s, rect = cfg
        stats["configs"] += 1
        stats["rect" if rect else "free"] += 1
        compare_with_scipy(pts, s, rect, stats)

    check()
    assert stats["configs"] >= 250
    assert stats["rect"] >= 50 and stats["free"] >= 50
    assert stats["neighbours"] >= 500  # the reference does find neighbours to compare
    assert stats["skipped_short"] <= 0.001 * stats["pairs"], stats
    # tangency needs s = d/2 to ~1e-9; only lattices and nice numbers make it this common
    assert stats["skipped_tangent"] <= 0.03 * stats["pairs"], stats


def test_near_collinear_chain_neighbours_are_consecutive():
    """Points on a line with 1e-9 m jitter: each one's neighbours are exactly its two adjacent."""
    rng = np.random.default_rng(3)
    x = np.cumsum(rng.uniform(0.5, 1.5, 12))
    pts = [(float(xi), float(1e-9 * rng.uniform(-1, 1))) for xi in x]
    for i, p in enumerate(pts):
        cell = limited_cell(p, 100.0, [(j, q) for j, q in enumerate(pts) if j != i])
        assert cell.neighbours == tuple(j for j in (i - 1, i + 1) if 0 <= j < len(pts))


def test_tangent_bisector_is_not_a_neighbour_and_relations_are_symmetric():
    """d = 2s exactly: W_i and W_j touch at one point, so they are not neighbours.

    The chord of a tangent line is ill-conditioned (~1e-8·s from rounding alone); computed from
    the rounded clip vertices it made spurious, one-sided neighbours in lattices spaced 2s.
    """
    pts = [(1.0, 1.0), (2.0, 1.0), (3.0, 1.0)]
    for i, p in enumerate(pts):
        assert limited_cell(p, 0.5, [(j, q) for j, q in enumerate(pts) if j != i]).neighbours == ()
    one_sided = relations = 0
    for s in (0.3, 0.5, 0.7, 1.5, 2.5, 3.0):
        for ox, oy in ((0.0, 0.0), (0.1, 0.7), (-3.3, 1.9), (10.05, -7.2)):
            for ang in (0.0, math.pi / 6, math.pi / 4):
                lattice = []
                for r in range(3):
                    for c in range(3):
                        x, y = 2 * s * c, 2 * s * r
                        lattice.append((ox + x * math.cos(ang) - y * math.sin(ang),
                                        oy + x * math.sin(ang) + y * math.cos(ang)))
                nbrs = {i: limited_cell(p, s, [(j, q) for j, q in enumerate(lattice)
                                               if j != i]).neighbours
                        for i, p in enumerate(lattice)}
                relations += sum(map(len, nbrs.values()))
                one_sided += sum(i not in nbrs[j] for i in nbrs for j in nbrs[i])
                if (ox, oy, ang) == (0.0, 0.0, 0.0):
                    assert all(v == () for v in nbrs.values())  # exact: all tangent
    assert one_sided == 0 and relations > 0  # rounding decides some, but both sides agree


def test_criterion_stops_early_in_a_large_lattice():
    """Cao's criterion examines only the ring around an interior lattice agent, not all 399."""
    pts = [(float(c), float(r)) for r in range(20) for c in range(20)]
    i = 10 * 20 + 10
    others = [(j, q) for j, q in enumerate(pts) if j != i]
    cell = limited_cell(pts[i], math.inf, others, (-0.5, 19.5, -0.5, 19.5))
    assert cell.neighbours == (i - 20, i - 1, i + 1, i + 20)
    # after the 4 axis neighbours R = √0.5 (the unit square's corner): the 4 diagonal ones at
    # d = √2 = 2R are examined (they touch a corner), the next ring (d = 2 > 2R) is not
    assert cell.candidates_used == 8
    assert abs(polygon_area(cell.polygon) - 1.0) < 1e-12


# --------------------------------------------------------------------------- tiling


@st.composite
def points_in_rect(draw):
    n = draw(st.integers(2, 30))
    w, h = draw(st.floats(1.0, 12.0)), draw(st.floats(1.0, 12.0))
    xs = draw(st.lists(st.floats(0.0, w), min_size=n, max_size=n))
    ys = draw(st.lists(st.floats(0.0, h), min_size=n, max_size=n))
    pts = np.column_stack([xs, ys]) - [0.3 * w, 0.6 * h]
    assume(_separated(pts, 1e-3))
    return pts, (-0.3 * w, 0.7 * w, -0.6 * h, 0.4 * h)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(points_in_rect())
def test_large_s_cells_tile_the_rectangle(cfg):
    pts, rect = cfg
    area_q = (rect[1] - rect[0]) * (rect[3] - rect[2])
    cells, polys = [], []
    for i, p in enumerate(map(tuple, pts)):
        cell = limited_cell(p, 1e3, [(j, tuple(q)) for j, q in enumerate(pts) if j != i], rect)
        cells.append(cell)
        polys.append(Polygon(outline(cell)))
        assert all(pc.kind == "tri" for pc in cell.pieces)  # Q is far inside the disk: no arcs
    masses = [uniform_moments(c.pieces, c.radius).mass for c in cells]
    assert math.isclose(sum(masses), area_q, rel_tol=1e-9)
    for a in range(len(polys)):
        assert math.isclose(polys[a].area, masses[a], rel_tol=1e-9, abs_tol=1e-12)
        for b in range(a + 1, len(polys)):
            # snap-rounded overlay: GEOS' floating overlay returns a whole cell as the
            # "intersection" of two cells whose shared edge differs by 1 ulp
            overlap = shapely.intersection(polys[a], polys[b], grid_size=1e-12).area
            assert overlap <= 1e-9 * area_q
    q_poly = box(rect[0], rect[2], rect[1], rect[3]).buffer(1e-9)
    assert all(q_poly.contains(poly) for poly in polys)  # inside Q, disjoint, areas sum to |Q|
    for cell, poly, m in zip(cells, polys, masses, strict=True):
        c = centroid(cell, uniform_moments(cell.pieces, cell.radius))
        assert poly.buffer(1e-9).contains(SPoint(c))
        assert np.allclose(c, poly.centroid.coords[0], atol=1e-9 * (1 + math.sqrt(m)))


def _halfplane(p, q, big: float) -> Polygon:
    """{x : |x − p| <= |x − q|} ∩ a big box, as a shapely polygon."""
    p, q = np.asarray(p), np.asarray(q)
    m, n = 0.5 * (p + q), (q - p) / np.hypot(*(q - p))
    t = np.array([-n[1], n[0]])
    return Polygon([m + big * t, m - big * t, m - big * t - big * n, m + big * t - big * n])


def shapely_cell(i: int, pts: np.ndarray, s: float, rect: Rect | None) -> Polygon:
    region = SPoint(pts[i]).buffer(s, quad_segs=2048)
    if rect is not None:
        region = region.intersection(box(rect[0], rect[2], rect[1], rect[3]))
    for j in range(len(pts)):
        if j != i:
            region = region.intersection(_halfplane(pts[i], pts[j], 10.0 * (s + 10.0)))
    return region


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("with_rect", [True, False])
def test_finite_s_regions_equal_shapely_reference(seed, with_rect):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 12))
    pts = rng.uniform(0.0, 8.0, (n, 2))
    s = float(rng.uniform(1.0, 4.0))
    rect = (0.5, 7.0, 0.0, 7.5) if with_rect else None
    checked = 0
    for i in range(n):
        x, y = pts[i]
        if rect is not None and not (rect[0] < x < rect[1] and rect[2] < y < rect[3]):
            continue
        cell = limited_cell(tuple(pts[i]), s, [(j, tuple(q)) for j, q in enumerate(pts) if j != i],
                            rect)
        m = uniform_moments(cell.pieces, s)
        ref = shapely_cell(i, pts, s, rect)
        assert m.mass == pytest.approx(ref.area, rel=1e-5, abs=1e-6)
        assert np.allclose(centroid(cell, m), ref.centroid.coords[0], atol=1e-5)
        checked += 1
    assert checked >= 2


def test_two_agents_closed_form():
    """W_0 = disk minus the circular segment beyond the bisector at h = d/2."""
    s, d = 2.0, 1.5
    h = d / 2
    cell = limited_cell((1.0, -2.0), s, [(7, (1.0 + d, -2.0))])
    m = uniform_moments(cell.pieces, s)
    segment = s * s * math.acos(h / s) - h * math.sqrt(s * s - h * h)
    assert cell.neighbours == (7,)
    assert m.mass == pytest.approx(math.pi * s * s - segment, rel=1e-14)
    # the segment's centroid is at 2·(s² − h²)^{3/2} / (3·area) from the centre
    seg_c = 2.0 * (s * s - h * h) ** 1.5 / (3.0 * segment)
    assert m.mx / m.mass == pytest.approx(-segment * seg_c / m.mass, rel=1e-12)
    assert abs(m.my) < 1e-14


def test_safety_radius_moves_the_bisector():
    s, d, r_saf = 3.0, 2.0, 0.25
    cell = limited_cell((0.0, 0.0), s, [(1, (d, 0.0))], safety=r_saf)
    xs = [x for x, _ in cell.polygon]
    assert max(xs) == pytest.approx(d / 2 - r_saf, abs=1e-15)
    # a neighbour at d = 2(s + r_saf) + ε is beyond the stopping radius and is never examined
    far = limited_cell((0.0, 0.0), s, [(1, (2 * (s + r_saf) + 1e-6, 0.0))], safety=r_saf)
    assert far.candidates_used == 0 and far.neighbours == ()


def test_clip_tags_the_new_edge():
    square = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]
    poly, tags = clip(square, [EDGE_AREA] * 4, 1.0, 0.0, 0.5, 9)  # keep x <= 0.5
    assert poly == [(0.0, 0.0), (0.5, 0.0), (0.5, 1.0), (0.0, 1.0)]
    assert tags == [EDGE_AREA, 9, EDGE_AREA, EDGE_AREA]
    assert clip(square, [EDGE_AREA] * 4, 1.0, 0.0, -0.5, 9) == ([], [])


def test_infinite_radius_needs_a_rectangle():
    with pytest.raises(ValueError, match="bounding rectangle"):
        limited_cell((0.0, 0.0), math.inf, [])


def test_outline_samples_the_arc_on_the_circle():
    cell = limited_cell((2.0, 3.0), 1.5, [])
    pts = np.array(outline(cell, arc_step_rad=2 * math.pi / 100))
    assert len(pts) == 100
    assert np.allclose(np.hypot(pts[:, 0] - 2.0, pts[:, 1] - 3.0), 1.5, atol=1e-14)


# --------------------------------------------------------------------------- optimised = reference


def _frozen(cell) -> tuple:
    """Everything a cell holds, as plain tuples (the two modules define their own classes)."""
    pieces = tuple((pc.kind, pc.a, pc.b, pc.tag, pc.angle) for pc in cell.pieces)
    return (cell.center, cell.radius, cell.polygon, cell.tags, pieces, cell.neighbours,
            cell.candidates_used)


def test_optimised_cells_equal_the_reference_implementation():
    """Bit-identical to tests/support/voronoi_reference.py: cells, neighbours, areas, outlines.

    Scattered, near-collinear and lattice configurations (lattices spaced 2s: tangent
    bisectors), with and without Q, with a safety radius, and s = ∞ (V_i ∩ Q, as ``metrics``).
    """
    stats: Counter = Counter()

    @settings(max_examples=150, deadline=None, derandomize=True, database=None)
    @given(configuration(), st.sampled_from([0.0, 0.05, 0.3]), st.booleans())
    def check(cfg, safety, unbounded):
        pts, s, rect = cfg
        s = math.inf if unbounded and rect is not None else s
        known = [(j, (float(x), float(y))) for j, (x, y) in enumerate(pts)]
        for i, p in known:
            args = (p, s, [kj for kj in known if kj[0] != i], rect, safety)
            new, old = limited_cell(*args), voronoi_reference.limited_cell(*args)
            assert _frozen(new) == _frozen(old)
            assert uniform_moments(new.pieces, s) == uniform_moments(old.pieces, s)
            assert outline(new) == voronoi_reference.outline(old)
            stats["cells"] += 1
            stats["neighbours"] += len(new.neighbours)
            stats["arcs"] += any(pc.kind == "sec" for pc in new.pieces)
            stats["unbounded"] += math.isinf(s)

    check()
    assert stats["cells"] >= 1000 and stats["neighbours"] >= 1500, stats
    assert stats["arcs"] >= 300 and stats["unbounded"] >= 100, stats


def test_optimised_clip_equals_the_reference_clip():
    """The public ``clip``: a cut, a half-plane holding or removing it all, a near-vertex cut."""
    square = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
    tags = [EDGE_AREA] * 4
    r2 = math.sqrt(0.5)
    for nx, ny, c in ((1.0, 0.0, 0.2), (r2, r2, 2.0), (1.0, 0.0, -3.0), (r2, r2, r2 * 2.0 - 1e-13),
                      (0.6, 0.8, 0.0), (-1.0, 0.0, 1.0 - 1e-13)):
        got = clip(square, tags, nx, ny, c, 7)
        assert got == voronoi_reference.clip(square, tags, nx, ny, c, 7)
        assert got[0] is not square
    poly, new_tags = clip(square, tags, 1.0, 0.0, 0.2, 7)
    assert new_tags == [EDGE_AREA, 7, EDGE_AREA, EDGE_AREA]
    assert np.allclose(poly, [(-1.0, -1.0), (0.2, -1.0), (0.2, 1.0), (-1.0, 1.0)], atol=1e-15)
