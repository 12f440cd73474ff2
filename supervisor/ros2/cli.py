"""The ROS 2 flags of ``covtrack run``, ``supervisor``, ``agent`` and ``target``, and the
``export`` verb (docs/ros2.md).

Every check here comes before anything is written or started: the ``ros2`` extra
(``runtime.ros2.require``: one line naming ``covtrack[ros2]``), ``--ros2`` or robots in the loop
with ``--centralized`` (the mirror works there; robots do not, and are refused), the names.
"""

from __future__ import annotations

from pathlib import Path

from covtrack.common.scenario.ros2_names import absolute
from covtrack.common.scenario.schema import ScenarioError

RANGE_HELP = ("how far DDS discovery reaches: localhost (loopback only, no multicast) or subnet "
              "(Cyclone DDS's defaults); sets ros2.range. A CYCLONEDDS_URI in the environment "
              "wins over both (default: the scenario's, localhost)")


def add_run_flags(p) -> None:
    """``--ros2`` and ``--ros2-range`` (``run``, ``supervisor``)."""
    g = p.add_argument_group("ROS 2 (docs/ros2.md; needs covtrack[ros2])")
    g.add_argument("--ros2", action="store_true",
                   help="publish every step on ROS 2: /covtrack/agents, /covtrack/targets, "
                        "/covtrack/markers, /covtrack/step (domain: ROS_DOMAIN_ID)")
    g.add_argument("--ros2-range", choices=["localhost", "subnet"], default=None,
                   help=RANGE_HELP)


def add_robot_flags(p, kind: str) -> None:
    """``agent --ros2-robot NAME`` / ``target --ros2-pose TOPIC``, and ``--ros2-range``."""
    g = p.add_argument_group("ROS 2 (docs/ros2.md; needs covtrack[ros2])")
    if kind == "agent":
        g.add_argument("--ros2-robot", default=None, metavar="NAME",
                       help="drive the ROS 2 robot NAME (/NAME/cmd_vel out, /NAME/odom in) "
                            "instead of moving (default: the scenario's [ros2] robots)")
    else:
        g.add_argument("--ros2-pose", default=None, metavar="TOPIC",
                       help="take the position each step from this geometry_msgs/PoseStamped "
                            "topic instead of the motion model")
    g.add_argument("--ros2-range", choices=["localhost", "subnet"], default=None,
                   help=RANGE_HELP)


def overrides(args) -> list[str]:
    """``--ros2-range`` as the ``--set`` item it stands for."""
    reach = getattr(args, "ros2_range", None)
    return [] if reach is None else [f'ros2.range="{reach}"']


def check_run(args, sc, centralized: bool = False) -> None:
    """Before anything starts: the extra if ROS 2 is used, and no robots with --centralized."""
    from covtrack.runtime.ros2 import require

    if centralized and sc.ros2.robots:
        raise ScenarioError(f"{sc.source}: ros2.robots: robots in the loop need the distributed "
                            "run; --centralized cannot drive them")
    if args.ros2:
        require("--ros2")
    elif sc.ros2.robots:
        require("ros2.robots")
    elif args.ros2_range is not None:
        raise ScenarioError("--ros2-range: only with --ros2 or ros2.robots (nothing else uses "
                            "ROS 2)")


def check_robot(args) -> None:
    """``covtrack agent/target``: the name and the extra, before the process starts."""
    from covtrack.runtime.ros2 import require

    for flag, value in (("--ros2-robot", getattr(args, "ros2_robot", None)),
                        ("--ros2-pose", getattr(args, "ros2_pose", None))):
        if value is not None:
            try:
                absolute(value, flag)
            except ValueError as exc:
                raise ScenarioError(str(exc)) from None
            require(flag)


def add_export(sub) -> None:
    p = sub.add_parser("export", help="write a run directory as a ROS 2 bag (MCAP)",
                       description="Write RUN/run.mcap: a ROS 2 bag (MCAP, CDR, ros2msg "
                       "schemas) of the topics of the live mirror (covtrack run --ros2), one "
                       "message per topic and step, from steps.jsonl and metrics.csv. "
                       "`ros2 bag play` and Foxglove open it (docs/ros2.md).")
    p.add_argument("run_dir", help="a run directory (runs/<run_id>)")
    p.add_argument("--mcap", action="store_true", help="write RUN/run.mcap (the one format)")


def cmd_export(args) -> int:
    from covtrack.runtime.ros2 import require

    if not args.mcap:
        raise ScenarioError("export: name a format: --mcap")
    require("export --mcap")
    from covtrack.supervisor.ros2.bag import export_mcap

    path = export_mcap(Path(args.run_dir))
    print(f"wrote {path}")
    return 0
