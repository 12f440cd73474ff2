"""The argument groups of the ``covtrack`` subcommands: Zenoh, low latency, faults; ``run`` and
``compare``; the help formatter every subcommand uses.

Help conventions: every flag's value has a short metavar saying what it is (``P`` a probability,
``MS`` milliseconds, ``S`` seconds, ``N`` an integer, ``PATH``, ``ID``, ``URL``), the unit is in
the help text, and the default is shown (``HelpFormatter``) unless there is none.

The fault flags (``supervisor.run.options.FAULT_FLAGS``: ``--loss`` … ``--reorder`` generated
from ``common.protocol.faults.FAULT_FIELDS``, then the others); each flag given becomes a
``--set faults.<key>=<value>`` item (``fault_overrides``), so the scenario's validator checks it
like a value in the file.
"""

from __future__ import annotations

import argparse

from covtrack.runtime.process_cli import HelpFormatter, add_parsers, zenoh_flags
from covtrack.supervisor.ros2 import cli as ros2_cli
from covtrack.supervisor.run.options import FAULT_FLAGS


def use_formatter(parser: argparse.ArgumentParser) -> None:
    """``HelpFormatter`` for ``parser`` and every subcommand below it."""
    parser.formatter_class = HelpFormatter
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                use_formatter(sub)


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


def flag_keys(args) -> dict[str, str]:
    """``{scenario key: "--flag value"}`` for every flag given that sets a scenario key (the
    fault flags, ``--kill``, ``--lease-ms``, ``--ros2-range``): an error about that key names
    the flag (``cli_hints.blame_flag``)."""
    out = {f"faults.{key}": f"{flag} {getattr(args, f'fault_{key}')}"
           for flag, key, *_ in FAULT_FLAGS if getattr(args, f"fault_{key}", None) is not None}
    kills = getattr(args, "kill", None) or []
    out |= {f"faults.kill[{i}]": f"--kill {k}" for i, k in enumerate(kills)}
    if kills:
        out["faults.kill"] = "--kill " + " --kill ".join(kills)
    if getattr(args, "lease_ms", None) is not None:
        out["faults.lease_ms"] = f"--lease-ms {args.lease_ms}"
    return out | ros2_cli.flag_keys(args)


def set_item(text: str) -> str:
    """``--set KEY=VALUE``: the syntax checked on the command line (the value by the scenario's
    validator)."""
    key, sep, _value = text.partition("=")
    if not sep or not all(part.strip() for part in key.split(".")):
        raise argparse.ArgumentTypeError(f"{text!r}: expected KEY=VALUE, e.g. run.steps=30")
    return text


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
                   type=set_item, help="override a scenario key (repeatable), e.g. --set "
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


def add_processes(sub) -> None:
    """``agent``, ``target``, ``router`` (``runtime.process_cli``), ``supervisor``, ``view``
    and ``resume``."""
    add_parsers(sub)
    p = sub.add_parser("supervisor", help="run the supervisor alone (compose, several hosts)")
    p.add_argument("scenario", help=SCENARIO_HELP)
    p.add_argument("--run-id", required=True, metavar="ID",
                   help="the run's id (every process of the run is given the same)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   type=set_item, help="override a scenario key (repeatable)")
    output_flags(p)
    p.add_argument("--process-timeout", type=float, default=60.0, metavar="S",
                   help="how long to wait for the robot processes: at the start, and for a lost "
                        "one to come back (a restart policy, a reconnection) [s]")
    low_latency_flag(p)
    zenoh_flags(p, lease_default=None)
    ros2_cli.add_run_flags(p)
    p = sub.add_parser("view", help="open a run's Rerun recording in the viewer")
    p.add_argument("run_dir", help="a run directory (runs/<run_id>) holding recording.rrd")
    p = sub.add_parser("resume", help="continue a distributed run whose supervisor died")
    p.add_argument("run_dir", help="the run directory to continue (runs/<run_id>)")
    p.add_argument("--rerun", default=None, choices=["file", "spawn", "serve", "connect", "off"],
                   help="Rerun recording (default: recording.rrd if rerun-sdk is installed)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    low_latency_flag(p)
