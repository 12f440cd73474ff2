"""Tests for common.control.tracking: Q(k), boundary agents, and why non-boundary agents can skip Q.

Claim (docs/architecture.md, "One step k", 3): an agent whose disk lies inside Q(k) gets the same
neighbours, mass and centroid with or without Q — so only boundary agents need ``Rect(k)``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from covtrack.common.control.tracking import (
    boundary_agents,
    bounding_rect,
    disk_inside,
    effective_sensing_radius,
)
from covtrack.common.geometry.density import centroid, gaussian_moments, uniform_moments
from covtrack.common.geometry.voronoi import limited_cell


def _cell_summary(p, s, known, rect):
    cell = limited_cell(p, s, known, rect)
    m = uniform_moments(cell.pieces, s)
    return cell.neighbours, m.mass, centroid(cell, m)


@st.composite
def formation(draw):
    """Agents on a jittered grid (as in the scenarios) and targets around them."""
    rows, cols = draw(st.integers(2, 6)), draw(st.integers(2, 6))
    h = draw(st.floats(1.0, 3.0))
    jit = draw(st.floats(0.0, 0.45)) * h
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    grid = np.array([(c * h, r * h) for r in range(rows) for c in range(cols)], dtype=float)
    agents = grid + rng.uniform(-jit, jit, grid.shape)
    span = np.ptp(agents, axis=0) + 2 * h
    targets = agents.min(axis=0) - h + rng.uniform(0, 1, (int(rng.integers(1, 13)), 2)) * span
    s = draw(st.floats(0.4, 2.0)) * h
    return [tuple(map(float, a)) for a in agents], [tuple(map(float, t)) for t in targets], s


def test_agents_inside_q_compute_the_same_cell_without_q():
    checked = []

    @settings(max_examples=150, deadline=None, derandomize=True, database=None)
    @given(formation())
    def check(case):
        agents, targets, s = case
        rect = bounding_rect([*agents, *targets])
        positions = dict(enumerate(agents))
        boundary = set(boundary_agents(positions, s, rect))
        for i, p in positions.items():
            if i in boundary:
                continue
            known = [(j, q) for j, q in positions.items() if j != i]
            n_q, mass_q, c_q = _cell_summary(p, s, known, rect)
            n_0, mass_0, c_0 = _cell_summary(p, s, known, None)
            assert n_q == n_0
            assert mass_q == pytest.approx(mass_0, rel=1e-12, abs=1e-12)
            assert c_q == pytest.approx(c_0, abs=1e-12)
            checked.append(i)

    check()
    assert len(checked) >= 300  # enough inner agents were compared


def test_boundary_agents_do_need_q():
    """Over random formations, Q changes the region of most boundary agents (test has teeth)."""
    rng = np.random.default_rng(11)
    changed = total = 0
    for _ in range(40):
        agents = [tuple(map(float, a)) for a in rng.uniform(0, 8, (8, 2))]
        targets = [tuple(map(float, t)) for t in rng.uniform(1, 7, (4, 2))]
        s = 2.0
        rect = bounding_rect([*agents, *targets])
        positions = dict(enumerate(agents))
        for i in boundary_agents(positions, s, rect):
            known = [(j, q) for j, q in positions.items() if j != i]
            _, mass_q, _ = _cell_summary(positions[i], s, known, rect)
            _, mass_0, _ = _cell_summary(positions[i], s, known, None)
            assert mass_q <= mass_0 + 1e-12  # Q only removes area
            total += 1
            changed += mass_q < mass_0 - 1e-6
    assert total > 100 and changed >= 0.8 * total


def test_corner_agent_quarter_disk():
    """An agent at Q's corner covers a quarter of its disk with Q, all of it without."""
    s = 3.0
    positions = {0: (0.0, 0.0), 1: (10.0, 10.0)}
    rect = bounding_rect(positions.values())
    assert rect == (0.0, 10.0, 0.0, 10.0)
    assert boundary_agents(positions, s, rect) == [0, 1]
    _, mass_q, c_q = _cell_summary((0.0, 0.0), s, [(1, (10.0, 10.0))], rect)
    _, mass_0, c_0 = _cell_summary((0.0, 0.0), s, [(1, (10.0, 10.0))], None)
    assert mass_q == pytest.approx(math.pi * s * s / 4, rel=1e-14)
    assert mass_0 == pytest.approx(math.pi * s * s, rel=1e-14)
    assert c_q == pytest.approx((4 * s / (3 * math.pi),) * 2, rel=1e-13)
    assert c_0 == pytest.approx((0.0, 0.0), abs=1e-14)


def test_importance_density_also_ignores_q_for_inner_agents():
    """The same holds for the Gaussian moments (the fan is the same)."""
    agents = [(float(x), float(y)) for x in range(0, 13, 2) for y in range(0, 13, 2)]
    targets = [(6.3, 5.1), (1.0, 11.0)]
    rect = bounding_rect([*agents, *targets])
    positions = dict(enumerate(agents))
    inner = [i for i in positions if i not in boundary_agents(positions, 1.5, rect)]
    assert len(inner) == 25
    for i in inner:
        known = [(j, q) for j, q in positions.items() if j != i]
        a = limited_cell(positions[i], 1.5, known, rect)
        b = limited_cell(positions[i], 1.5, known, None)
        ma, mb = gaussian_moments(a, targets, 0.5), gaussian_moments(b, targets, 0.5)
        assert centroid(a, ma) == pytest.approx(centroid(b, mb), abs=1e-12)


def test_bounding_rect_and_disk_inside():
    pts = [(1.0, 2.0), (-3.0, 5.0), (4.0, -1.0)]
    assert bounding_rect(pts) == (-3.0, 4.0, -1.0, 5.0)
    rect = (0.0, 10.0, 0.0, 10.0)
    assert disk_inside((5.0, 5.0), 5.0, rect)  # touching all four sides counts as inside
    assert not disk_inside((5.0, 5.0), 5.0 + 1e-12, rect)
    assert not disk_inside((0.5, 5.0), 1.0, rect)
    assert boundary_agents({3: (5.0, 5.0), 1: (0.5, 5.0), 2: (9.9, 9.9)}, 1.0, rect) == [1, 2]


def test_effective_sensing_radius():
    assert effective_sensing_radius(3.0, 6.0) == (3.0, False)
    assert effective_sensing_radius(3.0, 8.0) == (3.0, False)
    assert effective_sensing_radius(3.0, 5.0) == (2.5, True)
