"""Tests for common.metrics on hand-made configurations with closed-form values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from covtrack.common.metrics import (
    REGISTRY,
    View,
    connected,
    cost_H,
    evaluate,
    mean_dist_to_center,
    min_agent_spacing,
    mst_length,
    sum_dist_to_center,
    targets_covered,
)


def view(positions, *, targets=(), region=None, s=3.0, r=6.0, method="boundaries", sigma2=0.5):
    pos = positions if isinstance(positions, dict) else dict(enumerate(positions))
    return View(pos, list(targets), region, s, r, method, sigma2)


def rect_polar(p, rect):
    """∫∫_rect |q − p|² dq, closed form."""
    x0, x1, y0, y1 = rect
    ix = ((x1 - p[0]) ** 3 - (x0 - p[0]) ** 3) / 3.0 * (y1 - y0)
    iy = ((y1 - p[1]) ** 3 - (y0 - p[1]) ** 3) / 3.0 * (x1 - x0)
    return ix + iy


def test_cost_one_agent_square_inside_its_disk():
    """Q ⊂ B(p, s): H = the polar moment of Q about p."""
    p, rect = (0.3, -0.2), (-1.0, 1.5, -1.0, 0.5)
    h = cost_H(view([p], region=rect, s=5.0))
    assert h == pytest.approx(rect_polar(p, rect), rel=1e-14)
    # by hand: (1.2³ + 1.3³)/3 · 1.5 + (0.7³ + 0.8³)/3 · 2.5 = 1.9625 + 0.7125
    assert h == pytest.approx(2.675, rel=1e-14)


def test_cost_one_agent_disk_inside_q():
    """B(p, s) ⊂ Q: H = πs⁴/2 + s²(|Q| − πs²)."""
    s, rect = 1.5, (0.0, 10.0, 0.0, 8.0)
    h = cost_H(view([(4.0, 4.0)], region=rect, s=s))
    assert h == pytest.approx(math.pi * s**4 / 2 + s * s * (80.0 - math.pi * s * s), rel=1e-14)


def test_cost_two_agents_split_a_rectangle():
    """Agents at (1,1) and (3,1) in [0,4]x[0,2]: two 2x2 squares, each a⁴/6 about its centre."""
    h = cost_H(view([(1.0, 1.0), (3.0, 1.0)], region=(0.0, 4.0, 0.0, 2.0), s=10.0))
    assert h == pytest.approx(2 * 16.0 / 6.0, rel=1e-14)


def test_cost_with_importance_density():
    """φ = e^{−|q−p|²} centred on the agent, Q and s large: H = ∫ ρ² φ = 4πσ⁴ = π."""
    p = (0.5, 0.5)
    h = cost_H(view([p], targets=[p], region=(-20.0, 20.0, -20.0, 20.0), s=10.0,
                    method="importance"))
    assert h == pytest.approx(math.pi, rel=1e-10)
    # the s² part: s = 1, H = 4πσ⁴(1 − e^{−U}(1 + U)) + s²·2πσ² e^{−U}, U = s²/(2σ²) = 1
    h1 = cost_H(view([p], targets=[p], region=(-20.0, 20.0, -20.0, 20.0), s=1.0,
                     method="importance"))
    expected = math.pi * (1 - math.exp(-1.0) * 2.0) + math.pi * math.exp(-1.0)
    assert h1 == pytest.approx(expected, rel=1e-10)


def test_cost_without_region_is_nan():
    assert math.isnan(cost_H(view([(0.0, 0.0)])))


def test_distances_to_the_targets_centre():
    agents = [(0.0, 0.0), (6.0, 8.0), (3.0, 0.0)]
    targets = [(-1.0, 0.0), (1.0, 0.0)]  # centre (0, 0)
    v = view(agents, targets=targets)
    assert sum_dist_to_center(v) == pytest.approx(0.0 + 10.0 + 3.0, rel=1e-15)
    assert mean_dist_to_center(v) == pytest.approx(13.0 / 3, rel=1e-15)
    assert math.isnan(sum_dist_to_center(view(agents)))


def test_targets_covered_counts_targets_within_s():
    agents = [(0.0, 0.0), (10.0, 0.0)]
    targets = [(3.0, 0.0), (3.0 + 1e-9, 0.0), (10.0, -2.9), (5.0, 5.0), (0.0, 0.0)]
    assert targets_covered(view(agents, targets=targets, s=3.0)) == 3  # within s counts


def test_connectivity_and_mst_length():
    line = [(0.0, 0.0), (2.0, 0.0), (5.0, 0.0), (5.0, 4.0)]
    assert connected(view(line, r=4.0)) == 1.0
    assert mst_length(view(line, r=4.0)) == pytest.approx(2.0 + 3.0 + 4.0, rel=1e-15)
    assert connected(view(line, r=3.5)) == 0.0
    assert mst_length(view(line, r=3.5)) == pytest.approx(2.0 + 3.0, rel=1e-15)  # a forest


def test_min_agent_spacing_small_and_large():
    assert min_agent_spacing(view([(0.0, 0.0), (3.0, 4.0), (3.0, 5.5)])) == pytest.approx(1.5)
    assert math.isnan(min_agent_spacing(view([(0.0, 0.0)])))
    rng = np.random.default_rng(4)
    pts = rng.uniform(0, 50, (200, 2))  # > 64 agents: the k-d tree path
    d = np.hypot(*(pts[:, None] - pts[None, :]).transpose(2, 0, 1)) + np.eye(200) * 1e9
    assert min_agent_spacing(view([tuple(p) for p in pts])) == pytest.approx(d.min(), rel=1e-15)


def test_evaluate_returns_every_registered_metric():
    v = view([(0.0, 0.0), (2.0, 0.0)], targets=[(1.0, 0.0)], region=(-1.0, 3.0, -1.0, 1.0))
    out = evaluate(v)
    assert set(out) == set(REGISTRY) >= {"cost_H", "sum_dist_to_center", "connected"}
    assert out["sum_dist_to_center"] == 2.0 and out["targets_covered"] == 1.0
    assert out["cost_H"] == pytest.approx(2 * rect_polar((0.0, 0.0), (-1.0, 1.0, -1.0, 1.0)))
