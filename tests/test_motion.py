"""Tests for common.control.motion: Ando's gain is feasible and maximal; links survive; the
unicycle."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from covtrack.common.control.motion import (
    LINK_MARGIN,
    Unicycle,
    drive_unicycle,
    goal_position,
    limit_gain,
)

coord = st.floats(-50.0, 50.0)
point = st.tuples(coord, coord)


@st.composite
def gain_case(draw):
    """p, C, link radius L and 0–5 tree partners within 2L of p (the links of a tree)."""
    p = draw(point)
    link = draw(st.floats(0.1, 10.0))
    partners = []
    for _ in range(draw(st.integers(0, 5))):
        ang = draw(st.floats(0.0, 2 * math.pi))
        # anywhere in the disk, or in the margin band 2L(1 − LINK_MARGIN) < d < 2L
        frac = draw(st.one_of(st.floats(0.0, 1.0 - 1e-12), st.just(1.0 - 1e-10)))
        d = 2.0 * link * frac
        partners.append((p[0] + d * math.cos(ang), p[1] + d * math.sin(ang)))
    step = draw(st.one_of(st.floats(0.0, 4.0 * link), st.floats(0.0, 1e-6)))
    ang = draw(st.floats(0.0, 2 * math.pi))
    return p, (p[0] + step * math.cos(ang), p[1] + step * math.sin(ang)), partners, link


def _excess(p, c, partners, link, k):
    """For each partner: |p + K(C − p) − m| minus the limit that applies to it."""
    lim = link * (1.0 - LINK_MARGIN)
    x = (p[0] + k * (c[0] - p[0]), p[1] + k * (c[1] - p[1]))
    out = []
    for q in partners:
        m = (0.5 * (p[0] + q[0]), 0.5 * (p[1] + q[1]))
        out.append(math.dist(x, m) - max(lim, math.dist(p, m)))
    return out


@settings(max_examples=400, deadline=None, derandomize=True)
@given(gain_case())
def test_limit_gain_is_feasible_and_maximal(case):
    p, c, partners, link = case
    k = limit_gain(p, c, partners, link)
    assert 0.0 <= k <= 1.0
    tol = 1e-12 * (link + abs(p[0]) + abs(p[1]) + math.dist(p, c))
    excess = _excess(p, c, partners, link, k)
    goal = goal_position(p, c, partners, link)
    for q in partners:  # every limit holds: |p(k+1) − m_ij| <= link radius (or no farther)
        m = (0.5 * (p[0] + q[0]), 0.5 * (p[1] + q[1]))
        assert math.dist(goal, m) <= max(link, math.dist(p, m))
    assert all(e <= tol for e in excess)
    for t in (0.0, 0.25, 0.5, 0.9):  # the feasible set is an interval [0, K]
        assert all(e <= tol for e in _excess(p, c, partners, link, t * k))
    if all(e < -tol for e in _excess(p, c, partners, link, 1.0)):
        assert k == 1.0  # K = 1 whenever it is feasible
    if k < 1.0:
        assert max(excess) >= -1e-9 * link - tol  # K < 1 only if some limit is tight


def test_limit_gain_numbers():
    # C 4 m away along the link, L = 3: the far end of the disk around m = (1, 0) is x = 4
    p, q = (0.0, 0.0), (2.0, 0.0)
    assert limit_gain(p, (-4.0, 0.0), [q], 3.0) == pytest.approx((2 - 3e-9) / 4, rel=1e-15)
    assert limit_gain(p, (3.5, 0.0), [q], 3.0) == 1.0  # towards the partner, within L of m
    assert limit_gain(p, (4.0, 0.0), [q], 3.0) == pytest.approx(1 - 0.75e-9, rel=1e-15)
    assert limit_gain(p, (0.0, 0.0), [q], 3.0) == 1.0  # C = p
    assert limit_gain(p, (-4.0, 0.0), [], 3.0) == 1.0  # no tree neighbour
    assert limit_gain(p, (-4.0, 0.0), [(6.5, 0.0)], 3.0) == 0.0  # link already longer than r
    # two partners: the tighter one binds
    k = limit_gain(p, (0.0, 10.0), [(0.0, -2.0), (0.0, -5.0)], 3.0)
    assert k == pytest.approx((3.0 * (1 - 1e-9) - 2.5) / 10.0, rel=1e-9)


def test_a_link_in_the_margin_band_does_not_get_longer():
    p, q = (0.0, 0.0), (6.0 - 1e-9, 0.0)  # |p − m| = 3 − 5e-10 > (1 − 1e-9)·3
    assert limit_gain(p, (-1.0, 0.0), [q], 3.0) == 0.0  # away from m: stay
    assert limit_gain(p, (1.0, 0.0), [q], 3.0) == 1.0  # towards m: fine
    k = limit_gain(p, (0.0, 1.0), [q], 3.0)  # sideways: any move lengthens the link
    assert k == 0.0


# the pair below, with the exact limit L (no margin), ended 6.000000000000001 m apart: the link
# left the r-disk graph (found by a random search; the same happened in a centralised run)
ROUNDING_PAIR = (
    (0.826, -6.407),
    (1.1219941924270298, -5.7924325522220785),
    (-2.1991123268137356, -12.687808871008286),
    (4.427565761364959, 1.0706723738386017),
)


def test_tight_pair_stays_within_r_exactly():
    p, q, cp, cq = ROUNDING_PAIR
    a = goal_position(p, cp, [q], 3.0)
    b = goal_position(q, cq, [p], 3.0)
    assert 6.0 - 1e-8 < math.dist(a, b) <= 6.0


@st.composite
def pulling_apart(draw):
    p = draw(point)
    d = draw(st.floats(0.5, 6.0))
    ang = draw(st.floats(0.0, 2 * math.pi))
    u = (math.cos(ang), math.sin(ang))
    q = (p[0] + d * u[0], p[1] + d * u[1])
    assume(math.dist(p, q) <= 6.0)  # a link of the r-disk graph (d = 6 may round above)
    fp, fq = draw(st.floats(0.5, 10.0)), draw(st.floats(0.5, 10.0))
    jit = st.floats(-1e-3, 1e-3)
    cp = (p[0] - fp * u[0] + draw(jit), p[1] - fp * u[1] + draw(jit))
    cq = (q[0] + fq * u[0] + draw(jit), q[1] + fq * u[1] + draw(jit))
    return p, q, cp, cq


@settings(max_examples=300, deadline=None, derandomize=True)
@given(pulling_apart())
def test_both_ends_pulled_apart_keep_the_link(case):
    p, q, cp, cq = case
    assert math.dist(goal_position(p, cp, [q], 3.0), goal_position(q, cq, [p], 3.0)) <= 6.0


def test_unicycle_reaches_the_goal_within_tolerance():
    u = Unicycle(goal_tolerance_m=0.065, max_speed_m_per_s=0.1, dt_s=0.1)
    pos, heading = drive_unicycle((0.0, 0.0), 0.0, (1.0, 0.0), u)
    assert pos[1] == 0.0 and heading == 0.0  # straight ahead: no turn
    assert 1.0 - 0.065 <= pos[0] <= 1.0
    rng = np.random.default_rng(2)
    for _ in range(20):
        p, goal = tuple(rng.uniform(-2, 2, 2)), tuple(rng.uniform(-2, 2, 2))
        pos, heading = drive_unicycle(p, float(rng.uniform(-3, 3)), goal, u)
        assert math.dist(pos, goal) <= u.goal_tolerance_m
        assert -math.pi <= heading <= math.pi


def test_unicycle_turns_in_place_before_driving_backwards():
    """A goal behind the robot: cos(err) <= 0, so it turns without moving first."""
    u = Unicycle(goal_tolerance_m=0.01, max_speed_m_per_s=0.1, max_turn_rad_per_s=1.5, dt_s=0.1)
    pos, heading = drive_unicycle((0.0, 0.0), 0.0, (-1.0, 0.0), Unicycle(max_ticks=1))
    assert pos == (0.0, 0.0) and heading == pytest.approx(0.15)
    pos, _ = drive_unicycle((0.0, 0.0), 0.0, (-1.0, 0.0), u)
    assert math.dist(pos, (-1.0, 0.0)) <= 0.01
