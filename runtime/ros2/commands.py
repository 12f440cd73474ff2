"""A step's motion as ``geometry_msgs/Twist`` commands for a robot in the loop (pure).

- ``integrator`` (holonomic): one command, the velocity (p(k+1) − p(k)) / ``step_s`` in the
  robot's body frame (rotated by −yaw), held for ``step_s``.
- ``unicycle``: the go-to-goal controller of ``common.control.motion.drive_unicycle``, one
  command (v, ω) per control tick, each held for ``dt_s``.  Integrating them as the controller
  does (θ += ω·dt, then x += v·cos θ·dt, y += v·sin θ·dt) gives its pose bit for bit.

A command is ``(vx, vy, wz, hold_s)``.
"""

from __future__ import annotations

import math

from covtrack.common.control.motion import Unicycle, unicycle_ticks
from covtrack.common.types import Point

Command = tuple[float, float, float, float]


def integrator_command(p: Point, goal: Point, yaw: float, step_s: float) -> Command:
    """The one body-frame velocity that carries the robot from ``p`` to ``goal`` in step_s."""
    vx, vy = (goal[0] - p[0]) / step_s, (goal[1] - p[1]) / step_s
    c, s = math.cos(yaw), math.sin(yaw)
    return (c * vx + s * vy, -s * vx + c * vy, 0.0, step_s)


def unicycle_commands(p: Point, heading: float, goal: Point, u: Unicycle) -> list[Command]:
    """The controller's (v, 0, ω, dt) of every tick until it is within the goal tolerance."""
    return [(v, 0.0, w, u.dt_s) for v, w, *_pose in unicycle_ticks(p, heading, goal, u)]


def integrate(p: Point, yaw: float, commands: list[Command]) -> tuple[Point, float]:
    """Where ``commands`` take a robot at (p, yaw), integrated as the motion models do (the
    reference a stand-in robot follows): θ += ω·dt, then the body velocity rotated by θ."""
    x, y, th = p[0], p[1], yaw
    for vx, vy, wz, dt in commands:
        th += wz * dt
        c, s = math.cos(th), math.sin(th)
        x += (c * vx - s * vy) * dt
        y += (s * vx + c * vy) * dt
    return (x, y), math.atan2(math.sin(th), math.cos(th))
