"""Robots in the loop: an agent that drives a ROS 2 robot, a target that follows a pose topic.

``RobotLink`` (``covtrack agent --ros2-robot NAME``): each step the agent publishes its step's
motion on ``/<NAME>/cmd_vel`` (``commands``: each command held for its time, then a zero
``Twist``, the stop) and reports the pose of the first ``/<NAME>/odom`` message that comes after
the stop with the robot at rest (linear and angular speed at most ``REST``): position x, y and
yaw from the orientation.  The odometry must be in the map frame (the robot's ``odom`` frame at
the map's origin, or a localisation that publishes there).  No such message within
``timeout_s``: ``NoOdometry``, one line naming the topic.

``PoseFollower`` (``covtrack target --ros2-pose TOPIC``): the target's position at each step is
that of the newest ``geometry_msgs/PoseStamped`` received on TOPIC (waiting up to ``timeout_s``
for the first).
"""

from __future__ import annotations

import math
import time

from covtrack.common.scenario.ros2_names import absolute, robot_topics
from covtrack.runtime.ros2 import msgs
from covtrack.runtime.ros2.commands import Command
from covtrack.runtime.ros2.dds import Node, reliable

REST = 1e-3  # [m/s, rad/s] a robot whose odometry twist is this slow is at rest
POLL_S = 0.001


class NoOdometry(ConnectionError):
    """No odometry (or pose) came in time; the message names the topic.  A ConnectionError, as
    a router that cannot be reached: ``covtrack agent`` / ``target`` end with its one line."""


def yaw_of(q: msgs.Quaternion) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def quaternion(yaw: float) -> msgs.Quaternion:
    return msgs.Quaternion(0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw))


def at_rest(o: msgs.Odometry) -> bool:
    v, w = o.twist.twist.linear, o.twist.twist.angular
    return math.hypot(v.x, v.y, v.z) <= REST and math.hypot(w.x, w.y, w.z) <= REST


def _wait(reader, accept, timeout_s: float):
    """The first sample ``accept`` takes within ``timeout_s``, else None."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        for sample in reader.take(64):
            if isinstance(sample, msgs.Odometry | msgs.PoseStamped) and accept(sample):
                return sample
        time.sleep(POLL_S)
    return None


class RobotLink:
    """The agent's side of one robot: ``/<name>/cmd_vel`` out, ``/<name>/odom`` in."""

    def __init__(self, name: str, reach: str, timeout_s: float, node: Node | None = None):
        self.cmd_topic, self.odom_topic = robot_topics(name, "--ros2-robot")
        self.timeout_s = timeout_s
        self.node = node or Node(reach)
        self.cmd = self.node.writer(self.cmd_topic, msgs.Twist, reliable())
        self.odom = self.node.reader(self.odom_topic, msgs.Odometry, reliable())

    def drive(self, commands: list[Command]) -> tuple[float, float, float]:
        """Publish ``commands`` (each held for its time), stop; the pose (x, y, yaw) at rest."""
        for vx, vy, wz, hold_s in commands:
            self.cmd.write(msgs.Twist(msgs.Vector3(vx, vy, 0.0), msgs.Vector3(0.0, 0.0, wz)))
            time.sleep(hold_s)
        self.odom.take(1024)  # what came before the stop is not the pose at its end
        self.cmd.write(msgs.Twist())
        return self.pose(at_rest, "after the stop command, at rest")

    def pose(self, accept=lambda o: True, when: str = "") -> tuple[float, float, float]:
        o = _wait(self.odom, accept, self.timeout_s)
        if o is None:
            raise NoOdometry(f"no nav_msgs/msg/Odometry on {self.odom_topic} within "
                             f"{self.timeout_s:g} s {when} (ros2.odom_timeout_s)".rstrip())
        p = o.pose.pose
        return p.position.x, p.position.y, yaw_of(p.orientation)


class PoseFollower:
    """The newest ``PoseStamped`` on ``topic``."""

    def __init__(self, topic: str, reach: str, timeout_s: float, node: Node | None = None):
        self.topic = absolute(topic, "--ros2-pose")
        self.timeout_s = timeout_s
        self.node = node or Node(reach)
        self.reader = self.node.reader(self.topic, msgs.PoseStamped, reliable())
        self.last: msgs.PoseStamped | None = None

    def position(self) -> tuple[float, float]:
        for sample in self.reader.take(1024):
            if isinstance(sample, msgs.PoseStamped):
                self.last = sample
        if self.last is None:
            self.last = _wait(self.reader, lambda s: True, self.timeout_s)
        if self.last is None:
            raise NoOdometry(f"no geometry_msgs/msg/PoseStamped on {self.topic} within "
                             f"{self.timeout_s:g} s (ros2.odom_timeout_s)")
        p = self.last.pose.position
        return p.x, p.y
