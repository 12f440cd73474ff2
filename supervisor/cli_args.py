"""The argument groups of the ``covtrack`` subcommands: Zenoh, low latency, faults; ``run`` and
``compare``; the help formatter every subcommand uses.

Help conventions: every flag's value has a short metavar saying what it is (``P`` a probability,
``MS`` milliseconds, ``S`` seconds, ``N`` an integer, ``PATH``, ``ID``, ``URL``), the unit is in
the help text, and the default is shown (``HelpFormatter``) unless there is none.

The fault flags ``--loss`` … ``--reorder`` are generated from
``common.protocol.faults.FAULT_FIELDS`` (flag, type, help, range); each flag given becomes a
``--set faults.<key>=<value>`` item (``fault_overrides``), so the scenario's validator checks it
like a value in the file.
"""

from __future__ import annotations

import argparse
import textwrap

from covtrack.common.defaults import CONNECT_TIMEOUT_MS, LEASE_MS, LOCAL_ENDPOINT
from covtrack.common.protocol.faults import FAULT_FIELDS
from covtrack.supervisor.ros2 import cli as ros2_cli


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Descriptions wrapped paragraph by paragraph, an indented block (examples) kept as written;
    ``(default: X)`` after a flag's help, unless the help already names its default or there is
    none (None, False, an empty list)."""

    def _fill_text(self, text, width, indent):
        paragraphs = text.split("\n\n")
        return "\n\n".join(
            p if any(line.startswith("  ") for line in p.splitlines()[1:])
            else textwrap.fill(" ".join(p.split()), width, initial_indent=indent,
                               subsequent_indent=indent)
            for p in paragraphs)

    def _get_help_string(self, action):
        text = action.help or ""
        if (not action.option_strings or "default" in text.lower()
                or action.default in (None, False, [], argparse.SUPPRESS)):
            return text
        return f"{text} (default: %(default)s)"


def use_formatter(parser: argparse.ArgumentParser) -> None:
    """``HelpFormatter`` for ``parser`` and every subcommand below it."""
    parser.formatter_class = HelpFormatter
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                use_formatter(sub)


def zenoh_flags(p, *, lease_default: int | None = LEASE_MS) -> None:
    """The Zenoh flags; ``lease_default=None``: ``--lease-ms`` overrides the scenario's
    ``faults.lease_ms`` (the lease of every process of the run), as ``run`` and ``supervisor``
    use it."""
    p.add_argument("-e", "--connect", action="append", default=None, metavar="ENDPOINT",
                   help=f"Zenoh router endpoint, e.g. {LOCAL_ENDPOINT}")
    p.add_argument("--connect-timeout-ms", type=int, default=CONNECT_TIMEOUT_MS, metavar="MS",
                   help="keep retrying the router this long before giving up [ms] (> 0)")
    p.add_argument("--lease-ms", type=int, default=lease_default, metavar="MS",
                   help="Zenoh lease: a hung process is seen gone after about this long [ms]"
                        + ("" if lease_default is not None else
                           "; sets faults.lease_ms (every process of the run; default: the "
                           f"scenario's, {LEASE_MS} unless it says otherwise)"))
    p.add_argument("--zenoh-config", default=None, metavar="FILE",
                   help="JSON5 Zenoh config whose TLS / authentication sections are added")


# (flag, [faults] key, type, help, metavar): the link faults from their one definition, then the
# rest; a probability is P, a time MS (its unit), a seed N
FAULT_FLAGS = (*((f.flag, f.name, f.type, f"{f.help}; allowed {f.range_text()}",
                  f.unit.upper() or "P") for f in FAULT_FIELDS),
               ("--fault-seed", "seed", int, "seed of every fault draw", "N"),
               ("--policy", "policy", str, "what to do with a lost process", "{respawn,drop}"),
               ("--chaos-kill", "chaos_kill_prob", float,
                "per-step probability to kill an agent; allowed [0, 1]", "P"),
               ("--delivery", "delivery", str, "data plane, reliable | best-effort: with "
                                               "best-effort, lost and late beacons, targets and "
                                               "rects change the run", "MODE"),
               ("--deadline-ms", "deadline_ms", float, "best effort: a data message whose drawn "
                                                       "latency exceeds this is late; 0 = none",
                "MS"),
               ("--max-age-steps", "max_age_steps", int,
                "best effort: reuse a missing message's last copy this many steps old; 0 = never",
                "N"))


def fault_flags(p) -> None:
    g = p.add_argument_group("faults (each overrides the scenario's [faults] key; default: the "
                             "scenario's value)")
    for flag, key, typ, text, metavar in FAULT_FLAGS:
        g.add_argument(flag, dest=f"fault_{key}", type=typ, default=None, help=text,
                       metavar=metavar)
    g.add_argument("--kill", action="append", default=[], metavar="KIND:ID@step:K",
                   help="SIGKILL a process during a step, e.g. agent:3@step:10 (repeatable)")


def fault_overrides(args) -> list[str]:
    """The --set items equivalent to the fault flags given on the command line."""
    out = []
    for _flag, key, typ, _text, _metavar in FAULT_FLAGS:
        v = getattr(args, f"fault_{key}")
        if v is not None:
            out.append(f"faults.{key}={v!r}" if typ is not str else f'faults.{key}="{v}"')
    if args.kill:
        out.append("faults.kill=[" + ", ".join(f'"{k}"' for k in args.kill) + "]")
    return [*out, *lease_override(args)]


def lease_override(args) -> list[str]:
    """``--lease-ms`` of ``run`` and ``supervisor`` as the ``--set`` item it stands for."""
    return [] if args.lease_ms is None else [f"faults.lease_ms={args.lease_ms}"]


SCENARIO_HELP = ("a scenario TOML file, or the name of a shipped one (`covtrack scenarios` lists "
                 "them), e.g. scenarios/base.toml or base")


def add_run(sub) -> None:
    p = sub.add_parser("run", help="run a scenario (distributed by default)",
                       description="Run a scenario: one process per agent and per target over "
                       "Zenoh (default), or in this process with --centralized (the reference). "
                       "The run directory is OUT/RUN_ID (docs/outputs.md).")
    p.add_argument("scenario", help=SCENARIO_HELP)
    p.add_argument("--centralized", action="store_true", help="run in one process (reference)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario key (repeatable), e.g. --set "
                        "agents.sensing_radius_m=2.5 (keys: docs/scenarios.md)")
    p.add_argument("--run-id", default=None, metavar="ID",
                   help="run directory name (default: <run.name>-<date>-<time>-<hex>)")
    output_flags(p)
    p.add_argument("--rerun-connect", default=None, metavar="URL",
                   help="viewer URL for --rerun connect")
    p.add_argument("--step-timeout", type=float, default=60.0, metavar="S",
                   help="abort if a step does not complete in S seconds [s] (fault detection; "
                        "finite, > 0, at most 86400)")
    low_latency_flag(p)
    zenoh_flags(p, lease_default=None)
    fault_flags(p)
    ros2_cli.add_run_flags(p)


def output_flags(p) -> None:
    """``--out``, ``--rerun`` and ``--no-progress``: where a run's outputs go (``run``,
    ``supervisor``)."""
    p.add_argument("--out", default="runs", metavar="PATH", help="parent folder of run directories")
    p.add_argument("--rerun", default=None, choices=["file", "spawn", "serve", "connect", "off"],
                   help="where the Rerun recording goes (default: recording.rrd in the run if "
                        "rerun-sdk is installed, else none)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def low_latency_flag(p) -> None:
    g = p.add_mutually_exclusive_group()
    g.add_argument("--low-latency", dest="low_latency", action="store_const", const=True,
                   default=False,
                   help="keep every CPU out of slow idle states while the run lasts (a Linux PM "
                        "QoS request, /dev/cpu_dma_latency = 0, usually root; machine-wide, "
                        "costs power), or fail if it cannot be held; default: off")
    g.add_argument("--no-low-latency", dest="low_latency", action="store_const", const=False,
                   help="never ask for it (the default)")


def add_compare(sub) -> None:
    p = sub.add_parser("compare", help="compare two run directories step by step",
                       description="Compare two runs step by step: positions, goals and "
                       "centroids within --tol, the same MST edges, neighbour sets and boundary "
                       "flags. Parameter differences (scenario.toml) are printed first, as "
                       "information. Exit status 0 when the step records are equal, 1 if not.")
    p.add_argument("run_a", help="a run directory (runs/<run_id>)")
    p.add_argument("run_b", help="the run directory to compare it with")
    p.add_argument("--tol", type=float, default=1e-9, metavar="M",
                   help="position tolerance [m]")


DESCRIPTION = """\
Multi-robot simultaneous deployment and tracking with connectivity maintenance (Tardós,
Aragüés, Sagüés and Rubio, Sensors 2018): ground robots run Lloyd coverage with limited
sensing, keep the links of their minimum spanning tree and track aerial robots. Every robot
is its own process over Eclipse Zenoh; a centralised simulator is the reference."""
EPILOG = """\
examples:
  covtrack scenarios                                    the shipped scenarios
  covtrack run base                                     scenarios/base.toml, as processes
  covtrack run base --centralized --set run.steps=30    in one process, 30 steps
  covtrack run base --loss 0.2 --latency-ms 5           with faults on every link
  covtrack compare runs/A runs/B                        equal step records: exit 0
  covtrack sweep scenarios/sweeps/velocity.toml         a parametric study
  covtrack SUBCOMMAND --help                            the flags of one subcommand

Units: lengths in m, times as the flag says (MS milliseconds, S seconds); P is a probability.
Files written: docs/outputs.md; scenario keys: docs/scenarios.md."""


def add_robots(sub) -> None:
    """``agent`` and ``target``: one robot process each."""
    for kind, what in (("agent", "one ground robot"), ("target", "one aerial robot")):
        p = sub.add_parser(kind, help=f"run {what} process")
        p.add_argument("--run-id", required=True, metavar="ID", help="the run's id")
        p.add_argument("--id", type=int, required=True, metavar="N", help=f"{kind} id")
        p.add_argument("--scenario", required=True, metavar="PATH",
                       help="the run's scenario.toml")
        p.add_argument("--parent", type=int, default=None, metavar="PID",
                       help="exit when this pid is gone")
        if kind == "agent":
            p.add_argument("--start", default=None, metavar="X,Y",
                           help="start position [m] (default: the scenario's)")
            p.add_argument("--heading", type=float, default=0.0, metavar="RAD",
                           help="start heading [rad]")
        zenoh_flags(p)
        ros2_cli.add_robot_flags(p, kind)


def add_processes(sub) -> None:
    """``agent``, ``target``, ``supervisor``, ``router``, ``view`` and ``resume``."""
    add_robots(sub)
    p = sub.add_parser("supervisor", help="run the supervisor alone (compose, several hosts)")
    p.add_argument("scenario", help=SCENARIO_HELP)
    p.add_argument("--run-id", required=True, metavar="ID",
                   help="the run's id (every process of the run is given the same)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario key (repeatable)")
    output_flags(p)
    p.add_argument("--process-timeout", type=float, default=60.0, metavar="S",
                   help="how long to wait for the robot processes: at the start, and for a lost "
                        "one to come back (a restart policy, a reconnection) [s]")
    low_latency_flag(p)
    zenoh_flags(p, lease_default=None)
    ros2_cli.add_run_flags(p)
    p = sub.add_parser("router", help="run a Zenoh router (a Python session in router mode)")
    p.add_argument("-l", "--listen", action="append", default=None, metavar="ENDPOINT",
                   help=f"endpoint to listen on (default {LOCAL_ENDPOINT})")
    p.add_argument("--parent", type=int, default=None, metavar="PID",
                   help="exit when this pid is gone")
    p.add_argument("--zenoh-config", default=None, metavar="FILE",
                   help="JSON5 Zenoh config whose TLS / authentication sections are added")
    p = sub.add_parser("view", help="open a run's Rerun recording in the viewer")
    p.add_argument("run_dir", help="a run directory (runs/<run_id>) holding recording.rrd")
    p = sub.add_parser("resume", help="continue a distributed run whose supervisor died")
    p.add_argument("run_dir", help="the run directory to continue (runs/<run_id>)")
    p.add_argument("--rerun", default=None, choices=["file", "spawn", "serve", "connect", "off"],
                   help="Rerun recording (default: recording.rrd if rerun-sdk is installed)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    low_latency_flag(p)
