"""Mass, centroid and moments of a coverage region W_i for the two density functions.

Constant density (fictitious boundaries, static coverage): closed form, paper Eqs. 9–10
(Cortés et al. 2004), extended from polygons to the exact disk-bounded region: W_i is a fan
of triangles (0, a, b) and circular sectors around p_i (``common.geometry.voronoi.fan``), each with
a closed-form area, first moment and polar moment.

Importance functions (paper Eq. 12, Sec. 4.2): φ(q) = Σ_j exp(−|q − o_j|² / (2σ²)); σ² = 1/2 gives
the paper's e^{−|q−o|²}.  Integrals in polar coordinates around p_i: the radial integral of
ρ^m·exp(−|ρu − w|²/(2σ²)) is exact (truncated Gaussian moments through ``scipy.special.log_ndtr``);
the angular integral is Gauss–Legendre on sub-intervals split at the fan's breakpoints.  Every term
carries its own log-scale and the sum is shifted by the largest one (log-sum-exp), so the centroid
stays well defined when φ underflows on the whole cell — an agent 30 m from every target still
moves towards them, as in the paper.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from covtrack.common.geometry.voronoi import Cell, Piece

_LOG_SQRT_2PI = 0.5 * math.log(2.0 * math.pi)


@dataclass(frozen=True, slots=True)
class Moments:
    """∫ φ, ∫ (q − p) φ and ∫ |q − p|² φ over a region, each times exp(−log_scale)."""

    mass: float
    mx: float
    my: float
    polar: float
    log_scale: float = 0.0


def uniform_moments(pieces: tuple[Piece, ...], radius: float) -> Moments:
    """Closed-form moments of the fan for φ = 1 (relative to the fan's origin p_i)."""
    mass = mx = my = polar = 0.0
    for pc in pieces:
        if pc.kind == "tri":
            (ax, ay), (bx, by) = pc.a, pc.b
            area = 0.5 * (ax * by - ay * bx)
            mass += area
            mx += area * (ax + bx) / 3.0
            my += area * (ay + by) / 3.0
            polar += area / 6.0 * (ax * ax + ay * ay + bx * bx + by * by + ax * bx + ay * by)
        else:
            a0 = math.atan2(pc.a[1], pc.a[0])
            a1 = a0 + pc.angle
            s = radius
            mass += 0.5 * s * s * pc.angle
            mx += s**3 / 3.0 * (math.sin(a1) - math.sin(a0))
            my += -(s**3) / 3.0 * (math.cos(a1) - math.cos(a0))
            polar += 0.25 * s**4 * pc.angle
    return Moments(mass, mx, my, polar)


def centroid(cell: Cell, m: Moments) -> tuple[float, float]:
    """Absolute centroid C_i = p_i + first moment / mass (p_i itself if the mass vanishes)."""
    if not m.mass > 0.0:
        return cell.center
    return (cell.center[0] + m.mx / m.mass, cell.center[1] + m.my / m.mass)


@lru_cache(maxsize=8)
def _gauss_legendre(n: int) -> tuple[np.ndarray, np.ndarray]:
    x, w = np.polynomial.legendre.leggauss(n)
    return x, w


def _angular_nodes(pieces, radius: float, max_step: float, n: int):
    """θ nodes, weights and radial extents R(θ) covering the fan."""
    gx, gw = _gauss_legendre(n)
    th, wt, rr = [], [], []
    for pc in pieces:
        a0 = math.atan2(pc.a[1], pc.a[0])
        if pc.kind == "tri":
            cr = pc.a[0] * pc.b[1] - pc.a[1] * pc.b[0]
            if cr <= 0.0:
                continue
            span = math.atan2(cr, pc.a[0] * pc.b[0] + pc.a[1] * pc.b[1])
        else:
            span = pc.angle
        k = max(1, math.ceil(span / max_step))
        lo = a0 + span * np.arange(k)[:, None] / k
        t = (lo + (gx[None, :] + 1.0) * (0.5 * span / k)).ravel()
        th.append(t)
        wt.append(np.tile(gw * (0.5 * span / k), k))
        if pc.kind == "tri":
            ex, ey = pc.b[0] - pc.a[0], pc.b[1] - pc.a[1]
            rr.append(cr / (np.cos(t) * ey - np.sin(t) * ex))
        else:
            rr.append(np.full(t.shape, radius))
    if not th:
        return np.zeros(0), np.zeros(0), np.zeros(0)
    return np.concatenate(th), np.concatenate(wt), np.concatenate(rr)


def _log_interval(x0: np.ndarray, x1: np.ndarray) -> np.ndarray:
    """log(Φ(x1) − Φ(x0)) for x1 >= x0, stable in both tails.

    Each element takes the form stable for its side (upper tail when x0 > 0); only that form
    is evaluated (log_ndtr is the cost of the importance centroid).  scipy.special is imported
    here, not at the top: only the importance-function strategy needs it, and it is most of an
    agent's import time.
    """
    from scipy.special import log_ndtr

    out = np.empty(x0.shape)
    right = x0 > 0.0
    left = ~right
    with np.errstate(divide="ignore", invalid="ignore"):
        lo = log_ndtr(-x0[right])
        hi = log_ndtr(-x1[right])
        out[right] = lo + np.log1p(-np.exp(hi - lo))
        a = log_ndtr(x1[left])
        b = log_ndtr(x0[left])
        out[left] = a + np.log1p(-np.exp(b - a))
    return out


def _truncated_moments(x0: np.ndarray, x1: np.ndarray, kmax: int):
    """Scaled ∫_{x0}^{x1} x^k e^{−x²/2} dx for k = 0..kmax, and their log-scale (−shift)."""
    straddle = (x0 <= 0.0) & (x1 >= 0.0)
    shift = np.where(straddle, 0.0, 0.5 * np.minimum(x0 * x0, x1 * x1))
    e0 = np.exp(shift - 0.5 * x0 * x0)
    e1 = np.exp(shift - 0.5 * x1 * x1)
    t = [np.exp(_LOG_SQRT_2PI + _log_interval(x0, x1) + shift)]
    t.append(e0 - e1)
    for k in range(2, kmax + 1):
        t.append((k - 1) * t[k - 2] + x0 ** (k - 1) * e0 - x1 ** (k - 1) * e1)
    return t, -shift


def _radial(rho_max, u, w, sigma2: float, kmax: int):
    """∫_0^R ρ^(m) exp(−|ρu − w|²/(2σ²)) dρ for m = 1..kmax+1, as (values, log-scale)."""
    sig = math.sqrt(sigma2)
    b = -(u[:, None, 0] * w[None, :, 0] + u[:, None, 1] * w[None, :, 1])  # (nodes, targets)
    perp2 = np.maximum((w[None, :, 0] ** 2 + w[None, :, 1] ** 2) - b * b, 0.0)
    x0 = b / sig
    x1 = (rho_max[:, None] + b) / sig
    t, log_t = _truncated_moments(x0, x1, kmax + 1)
    powers = [(-b) ** e for e in range(kmax + 2)]  # (−b)^e, each computed once
    out = []
    for m in range(1, kmax + 2):
        acc = 0.0
        for j in range(m + 1):
            acc = acc + math.comb(m, j) * sig**j * powers[m - j] * t[j]
        out.append(np.maximum(acc * sig, 0.0))
    return out, log_t - perp2 / (2.0 * sigma2)


def gaussian_moments(
    cell: Cell,
    targets: list[tuple[float, float]],
    sigma2: float,
    *,
    pieces: tuple[Piece, ...] | None = None,
    radius: float | None = None,
    nodes: int = 8,
) -> Moments:
    """Moments of φ = Σ_j exp(−|q − o_j|²/(2σ²)) over a fan around p_i.

    Defaults: ``cell.pieces`` with ``cell.radius``; pass both to integrate another fan.
    """
    pieces = cell.pieces if pieces is None else pieces
    radius = cell.radius if radius is None else radius
    if not targets or not pieces:
        return Moments(0.0, 0.0, 0.0, 0.0)
    w = np.asarray(targets, dtype=float) - np.asarray(cell.center, dtype=float)
    dmin = float(np.sqrt((w * w).sum(axis=1)).min())
    s = radius if math.isfinite(radius) else max(1.0, dmin)
    step = min(0.2, max(0.02, 0.5 * math.sqrt(sigma2 / (s * max(dmin, 1e-9)))))
    th, wt, rr = _angular_nodes(pieces, radius, step, nodes)
    if th.size == 0:
        return Moments(0.0, 0.0, 0.0, 0.0)
    u = np.stack([np.cos(th), np.sin(th)], axis=1)
    (r1, r2, r3), log_w = _radial(rr, u, w, sigma2, 2)
    top = float(log_w.max())
    scale = np.exp(log_w - top) * wt[:, None]
    mass = float((scale * r1).sum())
    first = (scale * r2).sum(axis=1)
    mx = float((first * u[:, 0]).sum())
    my = float((first * u[:, 1]).sum())
    polar = float((scale * r3).sum())
    return Moments(mass, mx, my, polar, top)
