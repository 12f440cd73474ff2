"""The ROS 2 flags of the robot processes: ``covtrack agent --ros2-robot NAME``, ``covtrack
target --ros2-pose TOPIC`` and their ``--ros2-range`` (docs/ros2.md).

``runtime.process_cli`` adds them to the robots' parsers and calls :func:`check_robot` before
the process starts: a name ROS 2 would reject is refused with the rule it breaks, and a missing
``ros2`` extra in one line naming ``covtrack[ros2]``.  Nothing here imports Cyclone DDS (the
bridges do, ``runtime.ros2.bridge``, once a robot is driven).
"""

from __future__ import annotations

from covtrack.common.scenario.ros2_names import absolute
from covtrack.common.scenario.schema import ScenarioError
from covtrack.runtime.ros2 import require
from covtrack.runtime.ros2.config import RANGES

GROUP = "ROS 2 (docs/ros2.md; needs covtrack[ros2])"
RANGE_HELP = ("how far DDS discovery reaches: localhost (loopback only, no multicast) or subnet "
              "(Cyclone DDS's defaults); sets ros2.range. A CYCLONEDDS_URI in the environment "
              "wins over both (default: the scenario's, localhost)")


def range_flag(g) -> None:
    """``--ros2-range`` (every command that takes part in ROS 2)."""
    g.add_argument("--ros2-range", choices=list(RANGES), default=None, help=RANGE_HELP)


def add_robot_flags(p, kind: str) -> None:
    """``agent --ros2-robot NAME`` / ``target --ros2-pose TOPIC``, and ``--ros2-range``."""
    g = p.add_argument_group(GROUP)
    if kind == "agent":
        g.add_argument("--ros2-robot", default=None, metavar="NAME",
                       help="drive the ROS 2 robot NAME (/NAME/cmd_vel out, /NAME/odom in) "
                            "instead of moving (default: the scenario's [ros2] robots)")
    else:
        g.add_argument("--ros2-pose", default=None, metavar="TOPIC",
                       help="take the position each step from this geometry_msgs/PoseStamped "
                            "topic instead of the motion model")
    range_flag(g)


def check_robot(args) -> None:
    """``covtrack agent/target``: the name and the extra, before the process starts."""
    for flag, value in (("--ros2-robot", getattr(args, "ros2_robot", None)),
                        ("--ros2-pose", getattr(args, "ros2_pose", None))):
        if value is not None:
            try:
                absolute(value, flag)
            except ValueError as exc:
                raise ScenarioError(str(exc)) from None
            require(flag)
