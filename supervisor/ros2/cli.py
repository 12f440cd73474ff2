"""The ROS 2 flags of ``covtrack run`` and ``supervisor``, and the ``export`` verb
(docs/ros2.md); the robots' flags are ``runtime.ros2.cli``'s.

Every check here comes before anything is written or started: the ``ros2`` extra
(``runtime.ros2.require``: one line naming ``covtrack[ros2]``), robots in the loop with
``--centralized`` (the mirror works there; robots do not, and are refused), ``--ros2-range``
with nothing that uses ROS 2.
"""

from __future__ import annotations

from pathlib import Path

from covtrack.common.scenario.schema import ScenarioError
from covtrack.runtime.ros2 import cli as robot_cli
from covtrack.runtime.ros2 import require
from covtrack.supervisor.preflight import UsageError


def add_run_flags(p) -> None:
    """``--ros2`` and ``--ros2-range`` (``run``, ``supervisor``)."""
    g = p.add_argument_group(robot_cli.GROUP)
    g.add_argument("--ros2", action="store_true",
                   help="publish every step on ROS 2: /covtrack/agents, /covtrack/targets, "
                        "/covtrack/markers, /covtrack/step (domain: ROS_DOMAIN_ID)")
    robot_cli.range_flag(g)


def overrides(args) -> list[str]:
    """``--ros2-range`` as the ``--set`` item it stands for."""
    reach = getattr(args, "ros2_range", None)
    return [] if reach is None else [f'ros2.range="{reach}"']


def flag_keys(args) -> dict[str, str]:
    """``{scenario key: "--flag value"}`` of the ROS 2 flags that set a key (``--ros2-range``:
    ``ros2.range``), for ``cli_args.flag_keys``."""
    reach = getattr(args, "ros2_range", None)
    return {} if reach is None else {"ros2.range": f"--ros2-range {reach}"}


def check_run(ros2: bool, ros2_range: str | None, sc, *, centralized: bool = False) -> None:
    """Before anything starts: the extra if ROS 2 is used, no robots with --centralized, no
    --ros2-range with nothing that uses ROS 2."""
    if centralized and sc.ros2.robots:
        raise ScenarioError(f"{sc.source}: ros2.robots: robots in the loop need the distributed "
                            "run; --centralized cannot drive them")
    if ros2:
        require("--ros2")
    elif sc.ros2.robots:
        require("ros2.robots")
    elif ros2_range is not None:
        raise UsageError("--ros2-range: only with --ros2 or ros2.robots (nothing else uses "
                            "ROS 2)")


def add_export(sub) -> None:
    p = sub.add_parser("export", help="write a run directory as a ROS 2 bag (MCAP)",
                       description="Write RUN/run.mcap: a ROS 2 bag (MCAP, CDR, ros2msg "
                       "schemas) of the topics of the live mirror (covtrack run --ros2), one "
                       "message per topic and step, from steps.jsonl and metrics.csv. "
                       "`ros2 bag play` and Foxglove open it (docs/ros2.md).")
    p.add_argument("run_dir", help="a run directory (runs/<run_id>)")
    p.add_argument("--mcap", action="store_true", help="write RUN/run.mcap (the one format)")


def cmd_export(args) -> int:
    if not args.mcap:
        raise ScenarioError("export: name a format: --mcap")
    require("export --mcap")
    from covtrack.supervisor.ros2.bag import export_mcap

    path = export_mcap(Path(args.run_dir))
    print(f"wrote {path}")
    return 0
