"""The vectorised centralised step of large teams equals the scalar code every agent runs.

References: ``voronoi.limited_cell`` and ``density.centroid(uniform_moments)`` per cell (what an
agent process computes); ``lloyd.heard_within``, ``mst.prim(disk_graph)`` and networkx's MST
(``tests/test_mst.networkx_forest``) for the radio and the tree; ``simulate_step`` with the
batch switched off.  Equality is exact (==): the batch makes every number with the same float
operations.
"""

from __future__ import annotations

import math
from collections import Counter

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from covtrack.common import centralized
from covtrack.common.centralized import initial_state, simulate_step
from covtrack.common.control.lloyd import Params, heard_within
from covtrack.common.geometry.batch_fan import known_pairs, limited_cells
from covtrack.common.geometry.density import centroid, uniform_moments
from covtrack.common.geometry.mst import disk_graph, prim
from covtrack.common.geometry.pairs import RadioPairs, lex_order, nearest_first
from covtrack.common.geometry.voronoi import limited_cell, outline
from covtrack.common.scenario.schema import from_dict
from tests.test_mst import networkx_forest
from tests.test_voronoi import configuration


def _frozen(cell) -> tuple:
    pieces = tuple((pc.kind, pc.a, pc.b, pc.tag, pc.angle) for pc in cell.pieces)
    return (cell.center, cell.radius, cell.polygon, cell.tags, pieces, cell.neighbours,
            cell.candidates_used)


def _check_team(pts, s, rects, safety, known=None, deferred=False) -> Counter:
    """Every cell of the batch equals the scalar cell, and so do its uniform centroid and its
    outline (``deferred``: cells that make their polygon and pieces when read)."""
    pts = [(float(x), float(y)) for x, y in pts]
    if known is None:
        known = [[(j, q) for j, q in enumerate(pts) if j != i] for i in range(len(pts))]
    cells, cents, shapes = limited_cells(pts, s, rects, known_pairs(pts, known), safety,
                                         deferred=deferred)
    stats: Counter = Counter()
    for i, p in enumerate(pts):
        ref = limited_cell(p, s, known[i], rects[i], safety)
        assert _frozen(cells[i]) == _frozen(ref), i
        assert cells[i] == ref and hash(cells[i]) == hash(ref)
        assert cents[i] == centroid(ref, uniform_moments(ref.pieces, s)), i
        assert list(shapes[i]) == outline(ref), i
        stats["cells"] += 1
        stats["arcs"] += any(pc.kind == "sec" for pc in ref.pieces)
        stats["empty"] += not ref.polygon
        stats["neighbours"] += len(ref.neighbours)
    return stats


def test_batch_cells_equal_the_scalar_cells_on_random_teams():
    """Scattered, near-collinear and lattice teams (tangent bisectors), with and without Q
    (some agents with Q, some without, as boundary agents), safety radii, s = ∞."""
    stats: Counter = Counter()

    @settings(max_examples=150, deadline=None, derandomize=True, database=None)
    @given(configuration(), st.sampled_from([0.0, 0.05, 0.3]), st.booleans(), st.booleans(),
           st.booleans())
    def check(cfg, safety, unbounded, mixed, deferred):
        pts, s, rect = cfg
        s = math.inf if unbounded and rect is not None else s
        rects = [None if mixed and i % 2 and math.isfinite(s) else rect for i in range(len(pts))]
        stats.update(_check_team(pts, s, rects, safety, deferred=deferred))
        stats["deferred"] += deferred

    check()
    assert stats["cells"] >= 900 and stats["neighbours"] >= 1800, stats
    assert stats["arcs"] >= 200 and 30 <= stats["deferred"] <= 120, stats


def _lattice_known(pts, order):
    return [[(j, pts[j]) for j in order if j != i] for i in range(len(pts))]


_PTS5 = [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0), (0.5, 0.5)]
_PTS12 = [(2.0 * (k % 4), 2.0 * (k // 4)) for k in range(12)]
# case: (points, Q per agent or None, r_saf, known lists or None: all the others)
DEGENERATE = {
    # exactly on a line: parallel bisectors, unbounded strips
    "collinear": ([(1.5 * k, 0.0) for k in range(9)], None, 0.0, None),
    # d = 0: no bisector, still counted as examined
    "coincident": ([(0.0, 0.0), (0.0, 0.0), (1.0, 0.5), (1.0, 0.5), (-2.0, 1.0)], None, 0.0,
                   None),
    # a lattice 2s apart: every bisector touches the disk only
    "tangent": ([(6.0 * i, 6.0 * j) for i in range(4) for j in range(4)], None, 0.0, None),
    # nobody within reach: the whole disk
    "alone": ([(0.0, 0.0), (50.0, 0.0), (0.0, 50.0)], None, 0.0, None),
    # Q of zero height: cut down to nothing at the first clip
    "thin_rect": ([(float(k), 0.0) for k in range(6)], [(0.0, 5.0, 0.0, 0.0)] * 6, 0.0, None),
    # candidates known but all beyond 2R: none examined after the first
    "far": ([(0.0, 0.0), (0.5, 0.0), (5.9, 0.0), (-5.9, 0.3)], None, 0.0, None),
    # cells with different known sets (a partial radio)
    "duplicate_rows": (_PTS5, None, 0.0, [[(j, _PTS5[j]) for j in range(5) if j != i
                                             and (i + j) % 3] for i in range(5)]),
    # r_saf larger than half the distance: the cell touches p_i
    "safety_overlap": ([(0.0, 0.0), (0.4, 0.0), (0.0, 0.5), (3.0, 3.0)], None, 0.3, None),
    # known lists in no order, equal distances (a lattice): the ids decide
    "unsorted": (_PTS12, None, 0.0, _lattice_known(_PTS12, (7, 3, 11, 0, 5, 9, 1, 10, 2, 6,
                                                           8, 4))),
}


@pytest.mark.parametrize("deferred", [False, True])
@pytest.mark.parametrize("case", sorted(DEGENERATE))
def test_batch_cells_equal_the_scalar_cells_on_degenerate_teams(case, deferred):
    pts, rects, safety, known = DEGENERATE[case]
    stats = _check_team(pts, 3.0, rects or [None] * len(pts), safety, known, deferred)
    assert stats["cells"] == len(pts)
    if case == "thin_rect":
        assert stats["empty"] == len(pts)  # the degenerate Q really empties every cell
    if case == "tangent":
        assert stats["neighbours"] == 0 and stats["arcs"] == len(pts)


def test_a_cell_is_immutable_and_deferred_cells_are_made_once():
    pts = [(0.0, 0.0), (1.0, 0.0), (0.0, 1.5)]
    known = [[(j, q) for j, q in enumerate(pts) if j != i] for i in range(3)]
    calls = Counter()
    cells, _, _ = limited_cells(pts, 3.0, [None] * 3, known_pairs(pts, known), deferred=True)
    cell = cells[0]
    source = cell._source
    object.__setattr__(cell, "_source", lambda: (calls.update(["made"]), source())[1])
    assert cell.pieces is cell.pieces and cell.polygon == limited_cell(pts[0], 3.0,
                                                                      known[0]).polygon
    assert calls["made"] == 1
    with pytest.raises(AttributeError):
        cell.radius = 1.0
    assert "neighbours=(1, 2)" in repr(cell)


def test_the_integer_key_sorts_order_as_lexsort():
    rng = np.random.default_rng(5)
    for n in (0, 1, 50, 3000):
        owner = np.sort(rng.integers(0, 40, n))
        other = rng.integers(0, 100, n)
        d = rng.choice([0.0, -0.0, 1.5, 2.0, math.sqrt(2.0), 3.0], n)  # many ties
        keep = np.unique(owner * 1000 + other, return_index=True)[1]  # (owner, other) unique
        owner, other, d = owner[keep], other[keep], d[keep]
        want = np.lexsort((other, d, owner))
        assert (lex_order(owner, d, other) == want).all()
        assert (nearest_first(owner, d, other) == want).all()  # sorted input: the fast path
        shuffled = rng.permutation(len(owner))
        o, dd, ot = owner[shuffled], d[shuffled], other[shuffled]
        assert (nearest_first(o, dd, ot) == np.lexsort((ot, dd, o))).all()


def _positions(kind: str, n: int, rng) -> dict[int, tuple[float, float]]:
    if kind == "lattice":  # every link ties with many others: the ids decide the tree
        g = math.ceil(math.sqrt(n))
        return {i: (2.0 * (i % g), 2.0 * (i // g)) for i in range(n)}
    if kind == "clusters":  # several components: a forest; ids with gaps (agents gone)
        c = rng.uniform(-40, 40, (4, 2))
        return {3 * i + 1: tuple(map(float, c[i % 4] + rng.uniform(-4, 4, 2))) for i in range(n)}
    return {i: tuple(map(float, rng.uniform(-15, 15, 2))) for i in range(n)}


@pytest.mark.parametrize("kind", ["scattered", "lattice", "clusters"])
def test_radio_pairs_hear_and_span_as_the_scalar_code(kind):
    rng = np.random.default_rng(7)
    for n in (2, 30, 150):
        pos = _positions(kind, n, rng)
        r = 6.0 if kind == "lattice" else 5.0
        pairs = RadioPairs.of(pos, r)
        heard = dict(zip(pairs.ids, pairs.heard(pos), strict=True))
        for i, p in pos.items():
            want = heard_within(p, ((j, q) for j, q in pos.items() if j != i), r)
            assert list(heard[i].items()) == want
        forest = pairs.forest()
        assert forest == prim(disk_graph(pos, r))
        assert forest == networkx_forest(disk_graph(pos, r))


def _team(n: int, **over) -> dict:
    sc = {"run": {"name": "batch", "steps": 4, "seed": 3},
          "agents": {"count": n, "layout_spacing_m": 2.2, "sensing_radius_m": 3.0,
                     "comm_radius_m": 6.0},
          "tracking": {"method": "boundaries"},
          "targets": {"formation": {"kind": "grid", "rows": 3, "cols": 4, "spacing_m": 2.0,
                                    "center": [24.0, 8.0]},
                      "motion": {"kind": "linear", "velocity_m_per_step": [0.3, 0.1]}}}
    for path, value in over.items():
        section, key = path.split("__")
        sc[section][key] = value
    return sc


@pytest.mark.parametrize("over", [
    {},
    {"agents__noise_std_m": 0.05, "agents__safety_radius_m": 0.1},
    {"tracking__method": "importance", "tracking__area": [-5.0, 40.0, -5.0, 25.0]},
    {"tracking__method": "static", "tracking__area": [-5.0, 30.0, -5.0, 25.0]},
    {"tracking__information": "network"},
    {"agents__kinematics": "unicycle", "gaps": True},
], ids=["boundaries", "noise_safety", "importance", "static", "network", "unicycle_gaps"])
def test_simulate_step_batch_equals_the_per_agent_step(over, monkeypatch):
    """Whole step records (cells, centroids, goals, tree, Q) with and without the batch;
    ``gaps``: every 7th agent is gone (ids are not 0..N-1)."""
    over = dict(over)
    gaps = over.pop("gaps", False)
    sc = from_dict(_team(81, **over))
    params = Params.from_scenario(sc)
    runs, batch = [], centralized.BATCH_MIN
    assert len(sc.agents.positions) - gaps * 12 >= batch
    for batch_min in (batch, 10**9):
        monkeypatch.setattr(centralized, "BATCH_MIN", batch_min)
        state, recs = initial_state(sc), []
        if gaps:
            state.positions = {i: p for i, p in state.positions.items() if i % 7 != 3}
        for _ in range(3):
            rec, state = simulate_step(sc, params, state)
            recs.append(rec)
        runs.append(recs)
    assert runs[0] == runs[1]
    n = len(runs[0][-1]["agents"])
    assert sum(len(a["voronoi"]) for a in runs[0][-1]["agents"]) >= 3 * n  # the cells do meet
