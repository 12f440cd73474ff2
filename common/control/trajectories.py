"""Targets' formations and motions: closed-form trajectories of the aerial robots.

Reference: Tardós et al., "Simultaneous Deployment and Tracking Multi-Robot Strategies with
Connectivity Maintenance", Sensors 2018. Sec. 5: 3x4 rectangular formation at 0.3 m/step (grid,
linear). Sec. 6: ten quadrotors in a triangle (triangle), two targets separating (separating), two
targets on curves crossing at the centre (crossing). Sec. 7: "two straight sections joined by a
semicircle", every target keeping its linear speed in the curve, radii 750 mm outer and 150 mm
inner (u_turn). waypoints (a rigid formation whose centre follows a polyline) is our addition.

Every position is a pure, closed-form function of (Formation, Motion, target id, step k): no state,
no integration, so target processes and the centralised simulator agree bit for bit. Standard
library only: the target process imports this module and must stay light.

Conventions where the paper is silent:
- grid: id = row*cols + col; row r at y = cy + (r - (rows-1)/2)*spacing (row 0 lowest), column c
  at x = cx + (c - (cols-1)/2)*spacing.
- triangle: ``rows`` rows of 1, 2, ..., rows targets (ten = rows 4; cols ignored), equilateral
  lattice, apex (id 0) towards +y, rows spacing*sqrt(3)/2 apart, ids by x inside a row.
- points: ``center`` is ignored. ``formation_center`` is ``center`` for grid and triangle, the mean
  of the points for points.
- ``start_positions(f, m)`` is step 0 and overrides ``initial_positions(f)`` for crossing
  ((cx - L, cy -/+ h)) and waypoints (the formation translated so its centre is waypoints[0]).
- u_turn: the semicircle bulges towards +x (targets below the centre line turn counter-clockwise,
  above it clockwise). Keep the centre line outside the formation, as in the paper (3 rows 0.3 m
  apart, centre line 0.15 m past the inner row: radii 0.15, 0.45, 0.75 m); targets on both sides
  of it would meet in the curve.
- separating: target 0 moves along +direction, target 1 along -direction; in a 1x2 grid target 0
  is the left one, so direction (-1, 0) separates them and (1, 0) makes them pass through first.
- crossing: ``speed_m_per_step`` is the speed along x, x(k) = cx - L + v*k.
- stop_after_steps: position(k) = position(min(k, stop_after_steps)), every kind.
"""

import math
from dataclasses import dataclass

from covtrack.common.control.formations import (  # re-exported: the targets' public interface
    FORMATION_KINDS,
    Formation,
    check_formation,
    check_int,
    check_number,
    check_pair,
    check_points,
    check_positive,
    count,
    fail,
    formation_center,
    initial_positions,
)
from covtrack.common.types import Point

__all__ = ["FORMATION_KINDS", "MIN_TURN_RADIUS_M", "MOTION_KINDS", "Formation", "Motion",
           "along_polyline", "count", "formation_center", "initial_positions", "position",
           "positions", "start_positions", "validate"]

MOTION_KINDS = ("static", "linear", "u_turn", "separating", "crossing", "waypoints")
MIN_TURN_RADIUS_M = 1e-9  # u_turn: a target closer than this to the centre line has "radius 0"


@dataclass(frozen=True, slots=True)
class Motion:
    kind: str  # "static" | "linear" | "u_turn" | "separating" | "crossing" | "waypoints"
    velocity_m_per_step: tuple[float, float] = (0.3, 0.0)  # linear: rigid translation
    speed_m_per_step: float = 0.3  # u_turn, separating, crossing (along x), waypoints
    turn_x_m: float = 0.0  # u_turn: x where each target starts its semicircle
    turn_center_y_m: float = 0.0  # u_turn: y of the semicircles' common centre
    direction: tuple[float, float] = (1.0, 0.0)  # separating: direction of target 0 (normalised)
    half_length_m: float = 5.0  # crossing: curves span x in [cx - L, cx + L]
    amplitude_m: float = 2.0  # crossing: curve amplitude h
    waypoints: tuple[tuple[float, float], ...] = ()  # waypoints: path of the formation centre
    stop_after_steps: int | None = None  # position frozen from this step on


def position(f: Formation, m: Motion, target_id: int, k: int) -> Point:
    """Position of target ``target_id`` at step ``k`` (k >= 0)."""
    validate(f, m)
    i = check_int("target_id", target_id, 0, count(f) - 1)
    step = _effective_step(m, check_int("k", k, 0))
    return _position(m, initial_positions(f)[i], i, formation_center(f), step)


def positions(f: Formation, m: Motion, k: int) -> list[Point]:
    """Positions of every target at step ``k``, in id order: [position(f, m, i, k) for i]."""
    validate(f, m)
    step = _effective_step(m, check_int("k", k, 0))
    c = formation_center(f)
    return [_position(m, p0, i, c, step) for i, p0 in enumerate(initial_positions(f))]


def start_positions(f: Formation, m: Motion) -> list[Point]:
    """Positions at k = 0 (crossing and waypoints override ``initial_positions``)."""
    return positions(f, m, 0)


def _effective_step(m: Motion, k: int) -> int:
    return k if m.stop_after_steps is None else min(k, m.stop_after_steps)


def _position(m: Motion, p0: Point, i: int, c: Point, k: int) -> Point:
    return _MOTIONS[m.kind](m, p0, i, c, k)


def _static(m: Motion, p0: Point, i: int, c: Point, k: int) -> Point:
    return p0


def _linear(m: Motion, p0: Point, i: int, c: Point, k: int) -> Point:
    vx, vy = m.velocity_m_per_step
    return (p0[0] + k * vx, p0[1] + k * vy)


def _u_turn(m: Motion, p0: Point, i: int, c: Point, k: int) -> Point:
    # Arc length s = v*k: straight (+x) to turn_x, semicircle of radius |y0 - yc|, straight (-x).
    x0, y0 = p0
    xc, yc = m.turn_x_m, m.turn_center_y_m
    s = m.speed_m_per_step * k
    straight = xc - x0
    if s <= straight:
        return (x0 + s, y0)
    r = abs(y0 - yc)
    theta = (s - straight) / r
    if theta <= math.pi:
        return (xc + r * math.sin(theta), yc + (y0 - yc) * math.cos(theta))
    return (xc - (s - straight - math.pi * r), 2.0 * yc - y0)


def _separating(m: Motion, p0: Point, i: int, c: Point, k: int) -> Point:
    dx, dy = m.direction
    step = m.speed_m_per_step * k / math.hypot(dx, dy) * (1.0 if i == 0 else -1.0)
    return (p0[0] + step * dx, p0[1] + step * dy)


def _crossing(m: Motion, p0: Point, i: int, c: Point, k: int) -> Point:
    # u = x - cx goes from -L to +L and stops there; target 0 on +h sin, target 1 on -h sin.
    half = m.half_length_m
    u = min(m.speed_m_per_step * k, 2.0 * half) - half
    sign = 1.0 if i == 0 else -1.0
    return (c[0] + u, c[1] + sign * m.amplitude_m * math.sin(math.pi / 2.0 * u / half))


def _waypoints(m: Motion, p0: Point, i: int, c: Point, k: int) -> Point:
    wx, wy = along_polyline(m.waypoints, m.speed_m_per_step * k)
    return (wx + p0[0] - c[0], wy + p0[1] - c[1])


def along_polyline(path: tuple[tuple[float, float], ...], s: float) -> Point:
    """Point at arc length ``s`` >= 0 along ``path``; the last point once s >= its length."""
    for a, b in zip(path, path[1:], strict=False):
        seg = math.dist(a, b)
        if s < seg:
            t = s / seg
            return (a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]))
        s -= seg
    return (float(path[-1][0]), float(path[-1][1]))


_MOTIONS = {
    "static": _static,
    "linear": _linear,
    "u_turn": _u_turn,
    "separating": _separating,
    "crossing": _crossing,
    "waypoints": _waypoints,
}


def validate(f: Formation, m: Motion) -> None:
    """Raise ``ValueError`` naming the offending field and its value if (f, m) is unusable."""
    check_formation(f)
    _check_motion_fields(m)
    if m.kind in _KIND_CHECKS:
        check_positive("motion.speed_m_per_step", m.speed_m_per_step)
        _KIND_CHECKS[m.kind](f, m)


def _check_motion_fields(m: Motion) -> None:
    if m.kind not in MOTION_KINDS:
        fail("motion.kind", f"be one of {MOTION_KINDS}", m.kind)
    check_pair("motion.velocity_m_per_step", m.velocity_m_per_step)
    for name in ("speed_m_per_step", "turn_x_m", "turn_center_y_m", "half_length_m", "amplitude_m"):
        check_number(f"motion.{name}", getattr(m, name))
    check_pair("motion.direction", m.direction)
    check_points("motion.waypoints", m.waypoints, 0)
    if len(m.waypoints) > 0 and m.kind != "waypoints":
        fail("motion.waypoints", "be empty unless kind is 'waypoints'", m.waypoints)
    if m.stop_after_steps is not None:
        check_int("motion.stop_after_steps", m.stop_after_steps, 0)


def _check_u_turn(f: Formation, m: Motion) -> None:
    for i, (x0, y0) in enumerate(initial_positions(f)):
        if x0 > m.turn_x_m:
            note = f" (target {i} starts at x = {x0!r})"
            fail("motion.turn_x_m", "be >= every target's start x", m.turn_x_m, note)
        if abs(y0 - m.turn_center_y_m) < MIN_TURN_RADIUS_M:
            note = f" (target {i} starts at y = {y0!r}: semicircle radius 0)"
            fail("motion.turn_center_y_m", "differ from every start y", m.turn_center_y_m, note)


def _check_two_targets(f: Formation, m: Motion) -> None:
    if count(f) != 2:
        fail("formation", f"have exactly 2 targets for motion.kind {m.kind!r}", count(f))
    if m.kind == "separating" and math.hypot(*m.direction) == 0.0:
        fail("motion.direction", "be a non-zero vector", m.direction)
    if m.kind == "crossing":
        check_positive("motion.half_length_m", m.half_length_m)
        check_positive("motion.amplitude_m", m.amplitude_m)


def _check_waypoints(f: Formation, m: Motion) -> None:
    if len(m.waypoints) < 2:
        fail("motion.waypoints", "have >= 2 points", m.waypoints)


_KIND_CHECKS = {
    "u_turn": _check_u_turn,
    "separating": _check_two_targets,
    "crossing": _check_two_targets,
    "waypoints": _check_waypoints,
}
