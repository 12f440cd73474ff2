"""Tests for common.geometry.density: closed-form uniform moments and log-space Gaussian moments.

References: closed forms for disks, sectors and polygons; a brute-force fine grid (anti-aliased
cell indicator, log-sum-exp density) for the importance-function centroid.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from covtrack.common.geometry.density import centroid, gaussian_moments, uniform_moments
from covtrack.common.geometry.voronoi import limited_cell, outline

SIGMA2 = 0.5  # the paper's e^{−|q−o|²}


# --------------------------------------------------------------------------- uniform density


def test_full_disk_moments():
    s = 2.5
    m = uniform_moments(limited_cell((3.0, -1.0), s, []).pieces, s)
    assert m.mass == pytest.approx(math.pi * s * s, rel=1e-15)
    assert m.polar == pytest.approx(0.5 * math.pi * s**4, rel=1e-15)
    assert abs(m.mx) < 1e-14 and abs(m.my) < 1e-14


def test_square_inside_disk_moments():
    """Q = [0, 2] x [0, 1] inside B(p, 10): area 2, centroid (1, 0.5), polar moment about p."""
    p = (0.5, 0.25)
    cell = limited_cell(p, 10.0, [], (0.0, 2.0, 0.0, 1.0))
    m = uniform_moments(cell.pieces, 10.0)
    assert m.mass == pytest.approx(2.0, rel=1e-15)
    assert centroid(cell, m) == pytest.approx((1.0, 0.5), abs=1e-15)
    # ∫∫ (x − px)² + (y − py)² over the rectangle, closed form
    ix = ((2.0 - p[0]) ** 3 - (0.0 - p[0]) ** 3) / 3.0 * 1.0
    iy = ((1.0 - p[1]) ** 3 - (0.0 - p[1]) ** 3) / 3.0 * 2.0
    assert m.polar == pytest.approx(ix + iy, rel=1e-14)


def test_quarter_disk_at_a_corner():
    """An agent at Q's corner: W = a quarter disk, centroid 4s/(3π) along both axes."""
    s = 3.0
    cell = limited_cell((0.0, 0.0), s, [], (0.0, 10.0, 0.0, 10.0))
    m = uniform_moments(cell.pieces, s)
    assert m.mass == pytest.approx(math.pi * s * s / 4, rel=1e-14)
    c = 4 * s / (3 * math.pi)
    assert centroid(cell, m) == pytest.approx((c, c), rel=1e-13)


def test_empty_region_centroid_is_the_agent():
    cell = limited_cell((1.0, 2.0), 1.0, [])
    assert centroid(cell, uniform_moments((), 1.0)) == (1.0, 2.0)


# ---------------------------------------------------------------------- Gaussian: closed form


@pytest.mark.parametrize("s", [0.3, 1.0, 3.0, 8.0])
def test_gaussian_on_a_disk_centred_on_the_target(s):
    """φ = e^{−ρ²/2σ²} on B(o, s): mass 2πσ²(1 − e^{−U}), polar 4πσ⁴(1 − e^{−U}(1 + U))."""
    o = (1.5, -0.5)
    cell = limited_cell(o, s, [])
    m = gaussian_moments(cell, [o], SIGMA2)
    u = s * s / (2 * SIGMA2)
    scale = math.exp(m.log_scale)
    assert m.mass * scale == pytest.approx(2 * math.pi * SIGMA2 * -math.expm1(-u), rel=1e-12)
    expected_polar = 4 * math.pi * SIGMA2**2 * (1 - math.exp(-u) * (1 + u))
    assert m.polar * scale == pytest.approx(expected_polar, rel=1e-10)
    assert centroid(cell, m) == pytest.approx(o, abs=1e-12)


def test_gaussian_centroid_is_the_target_when_the_disk_holds_it_all():
    o = (0.7, 0.4)
    cell = limited_cell((0.0, 0.0), 12.0, [])
    m = gaussian_moments(cell, [o], SIGMA2)
    assert centroid(cell, m) == pytest.approx(o, abs=1e-12)
    assert m.mass * math.exp(m.log_scale) == pytest.approx(2 * math.pi * SIGMA2, rel=1e-12)


# ------------------------------------------------------------------ Gaussian: grid reference


def _signed_distance(cell, x, y):
    """max over W_i's constraints of their signed distances (> 0 outside), relative coords."""
    px, py = cell.center
    qx, qy = x - px, y - py
    sd = np.hypot(qx, qy) - cell.radius
    poly = cell.polygon
    for k in range(len(poly)):
        (ax, ay), (bx, by) = poly[k], poly[(k + 1) % len(poly)]
        ex, ey = bx - ax, by - ay
        n = math.hypot(ex, ey)
        sd = np.maximum(sd, (ey * (qx - ax) - ex * (qy - ay)) / n)  # CCW: outward normal
    return sd


def _grid_moments(cell, targets, sigma2, box, h):
    x0, x1, y0, y1 = box
    x, y = np.meshgrid(np.arange(x0 + h / 2, x1, h), np.arange(y0 + h / 2, y1, h))
    inside = np.clip(0.5 - _signed_distance(cell, x, y) / h, 0.0, 1.0)  # anti-aliased
    logphi = np.full(x.shape, -np.inf)
    for ox, oy in targets:
        logphi = np.logaddexp(logphi, -((x - ox) ** 2 + (y - oy) ** 2) / (2 * sigma2))
    top = logphi[inside > 0].max()
    w = inside * np.exp(logphi - top)
    return x, y, w, top


def grid_centroid(cell, targets, sigma2, h):
    """Brute-force centroid: coarse grid over the cell, then a fine grid where φ matters."""
    pts = np.array(outline(cell, arc_step_rad=1e-3))
    box = (pts[:, 0].min(), pts[:, 0].max(), pts[:, 1].min(), pts[:, 1].max())
    x, y, w, _ = _grid_moments(cell, targets, sigma2, box, 0.02)
    keep = w > 1e-16 * w.max()
    pad = 0.05
    box = (x[keep].min() - pad, x[keep].max() + pad, y[keep].min() - pad, y[keep].max() + pad)
    x, y, w, top = _grid_moments(cell, targets, sigma2, box, h)
    mass = w.sum()
    return np.array([(w * x).sum() / mass, (w * y).sum() / mass]), mass * h * h, top


def _scene(seed: int):
    rng = np.random.default_rng(seed)
    agents = rng.uniform(-3.0, 3.0, (6, 2))
    targets = [tuple(t) for t in rng.uniform(-4.0, 4.0, (int(rng.integers(1, 13)), 2))]
    return agents, targets


@pytest.mark.parametrize("seed", range(5))
def test_gaussian_centroid_matches_brute_force_grid(seed):
    agents, targets = _scene(seed)
    s = 3.0
    rect = (-4.0, 4.0, -4.0, 4.0) if seed % 2 else None
    for i in (0, 1):
        others = [(j, tuple(q)) for j, q in enumerate(agents) if j != i]
        cell = limited_cell(tuple(agents[i]), s, others, rect)
        m = gaussian_moments(cell, targets, SIGMA2)
        ref, ref_mass, top = grid_centroid(cell, targets, SIGMA2, h=0.004)
        assert np.hypot(*(np.array(centroid(cell, m)) - ref)) < 1e-3
        assert m.mass * math.exp(m.log_scale - top) == pytest.approx(ref_mass, rel=1e-3)


def test_gaussian_with_a_target_on_the_cell_border():
    """A target exactly on the bisector: the density peaks on W_i's edge."""
    cell = limited_cell((0.0, 0.0), 3.0, [(1, (2.0, 0.0))])
    targets = [(1.0, 0.3), (-2.0, 1.0)]
    m = gaussian_moments(cell, targets, SIGMA2)
    ref, _, _ = grid_centroid(cell, targets, SIGMA2, h=0.004)
    assert np.hypot(*(np.array(centroid(cell, m)) - ref)) < 1e-3


def test_far_agent_naive_underflows_but_log_space_moves_it_towards_the_targets():
    """Agent ≥ 30 m from every target: exp(−|q − o|²) is exactly 0.0 on the whole cell."""
    targets = [(0.0, 0.0), (1.0, 0.5), (-0.5, 1.0)]
    p = (34.0, 6.0)
    s = 3.0
    assert min(math.dist(p, t) for t in targets) >= 30.0
    cell = limited_cell(p, s, [(1, (33.0, 9.0))])
    # naive computation: the density underflows to 0 at every grid point -> 0/0
    pts = np.array(outline(cell, arc_step_rad=1e-3))
    x, y = np.meshgrid(np.linspace(pts[:, 0].min(), pts[:, 0].max(), 400),
                       np.linspace(pts[:, 1].min(), pts[:, 1].max(), 400))
    inside = _signed_distance(cell, x, y) <= 0
    phi = sum(np.exp(-((x - ox) ** 2 + (y - oy) ** 2) / (2 * SIGMA2)) for ox, oy in targets)
    assert inside.sum() > 10_000 and phi[inside].max() == 0.0
    with np.errstate(invalid="ignore"):
        naive = (phi * inside * x).sum() / (phi * inside).sum()
    assert math.isnan(naive)
    # ours: finite, on the side of the targets, equal to the log-space grid reference
    m = gaussian_moments(cell, targets, SIGMA2)
    assert m.mass > 0.0 and m.log_scale < -700.0
    c = np.array(centroid(cell, m))
    assert np.all(np.isfinite(c))
    ref, _, _ = grid_centroid(cell, targets, SIGMA2, h=0.001)
    assert np.hypot(*(c - ref)) < 1e-3
    toward = np.mean(targets, axis=0) - np.array(p)
    step = c - np.array(p)
    assert step @ toward / (np.hypot(*step) * np.hypot(*toward)) > 0.95
    assert 2.5 < np.hypot(*step) <= s  # the mass sits at the cell's far edge, near the targets


@pytest.mark.parametrize("distance", [5.0, 12.0, 60.0, 200.0])
def test_log_scale_is_consistent_with_distance(distance):
    """log(mass) + log_scale ≈ −(d − s)²/(2σ²) + O(log d): the scale carries the underflow."""
    s = 2.0
    cell = limited_cell((distance, 0.0), s, [])
    m = gaussian_moments(cell, [(0.0, 0.0)], SIGMA2)
    log_mass = math.log(m.mass) + m.log_scale
    nearest = -((distance - s) ** 2) / (2 * SIGMA2)
    assert nearest - 10.0 < log_mass < nearest
    c = centroid(cell, m)
    assert c[0] < distance - 0.9 * s and abs(c[1]) < 1e-9


def test_no_targets_gives_zero_mass_and_the_agent_stays():
    cell = limited_cell((1.0, 1.0), 2.0, [])
    m = gaussian_moments(cell, [], SIGMA2)
    assert m.mass == 0.0 and centroid(cell, m) == (1.0, 1.0)
