"""Motion: connectivity-preserving gain (Ando et al. 1999) and the agents' kinematics.

Control law (paper Eq. 11): p_i(k+1) = p_i(k) + K (C_i − p_i(k)).  For every tree link (i, j),
p_i(k+1) must stay within ``link_radius`` of m_ij = (p_i(k) + p_j(k)) / 2.  With link_radius = r/2
both ends stay in one disk of diameter r, so |p_i(k+1) − p_j(k+1)| <= r and the tree survives the
step.  (The paper's text says radius r; r/2 is what makes the guarantee hold — see docs.)  K is the
largest value in [0, 1] that meets every limit: each limit is a quadratic inequality in K whose
feasible set is an interval containing 0, so K = min(1, upper roots).

Kinematics: ``integrator`` (the agent reaches its goal exactly) or ``unicycle`` (paper Sec. 7:
differential-drive robots with a go-to-goal controller that stops within a goal tolerance).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator
from dataclasses import dataclass

from covtrack.common.types import Point

LINK_MARGIN = 1e-9  # relative; see limit_gain


def limit_gain(p: Point, c: Point, partners: Iterable[Point], link_radius: float) -> float:
    """Largest K in [0, 1] with |p + K(c − p) − (p + q)/2| <= link_radius for every partner q.

    The limit actually used is (1 − LINK_MARGIN)·link_radius: with the exact limit both ends of
    a tight link land on its circle and rounding can make |p_i(k+1) − p_j(k+1)| = r + 1 ulp,
    which drops the link from the r-disk graph and can split the network.  A link already in
    the margin band may not get longer (its end stays as close to m_ij as it is now).
    """
    dx, dy = c[0] - p[0], c[1] - p[1]
    a = dx * dx + dy * dy
    if a == 0.0:
        return 1.0
    lim2 = (link_radius * (1.0 - LINK_MARGIN)) ** 2
    k = 1.0
    for q in partners:
        ox, oy = 0.5 * (p[0] - q[0]), 0.5 * (p[1] - q[1])  # p − m
        b = dx * ox + dy * oy
        o2 = ox * ox + oy * oy
        if o2 > link_radius * link_radius:
            return 0.0  # the link is already longer than 2·link_radius: do not move
        c0 = min(o2 - lim2, 0.0)
        root = math.sqrt(b * b - a * c0)
        # the larger root of a K² + 2b K + c0, in the form without cancellation
        upper = (root - b) / a if b <= 0.0 else -c0 / (b + root)
        k = min(k, max(0.0, upper))
    return k


def goal_position(p: Point, c: Point, partners: Iterable[Point], link_radius: float) -> Point:
    """p_i(k+1) for an integrator agent: p + K (C − p) with the Ando limit."""
    k = limit_gain(p, c, partners, link_radius)
    return (p[0] + k * (c[0] - p[0]), p[1] + k * (c[1] - p[1]))


@dataclass(frozen=True, slots=True)
class Unicycle:
    """Go-to-goal controller of a differential-drive robot (paper Sec. 7)."""

    goal_tolerance_m: float = 0.065
    max_speed_m_per_s: float = 0.1
    max_turn_rad_per_s: float = 1.5
    dt_s: float = 0.1
    max_ticks: int = 10_000


def unicycle_ticks(p: Point, heading: float, goal: Point,
                   u: Unicycle) -> Iterator[tuple[float, float, float, float, float]]:
    """The go-to-goal controller tick by tick, from (p, heading) until within the goal
    tolerance: each tick's speed v and turn rate ω, and the pose (x, y, θ) after it."""
    x, y, th = p[0], p[1], heading
    for _ in range(u.max_ticks):
        ex, ey = goal[0] - x, goal[1] - y
        dist = math.hypot(ex, ey)
        if dist <= u.goal_tolerance_m:
            return
        err = math.atan2(ey, ex) - th
        err = math.atan2(math.sin(err), math.cos(err))
        w = max(-u.max_turn_rad_per_s, min(u.max_turn_rad_per_s, 2.0 * err))
        v = min(u.max_speed_m_per_s, dist / u.dt_s) * max(0.0, math.cos(err))
        th += w * u.dt_s
        x += v * math.cos(th) * u.dt_s
        y += v * math.sin(th) * u.dt_s
        yield v, w, x, y, th


def drive_unicycle(p: Point, heading: float, goal: Point, u: Unicycle) -> tuple[Point, float]:
    """Drive from (p, heading) until within the goal tolerance; returns (position, heading)."""
    x, y, th = p[0], p[1], heading
    for _v, _w, x, y, th in unicycle_ticks(p, heading, goal, u):  # noqa: B007 - the last pose
        pass
    return (x, y), math.atan2(math.sin(th), math.cos(th))
