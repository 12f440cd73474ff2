"""The argument groups of the ``covtrack`` subcommands: Zenoh, low latency, faults; ``run`` and
``compare``.

The fault flags ``--loss`` … ``--reorder`` are generated from
``common.protocol.faults.FAULT_FIELDS`` (flag, type, help, range); each flag given becomes a
``--set faults.<key>=<value>`` item (``fault_overrides``), so the scenario's validator checks it
like a value in the file.
"""

from __future__ import annotations

from covtrack.common.defaults import CONNECT_TIMEOUT_MS, LEASE_MS, LOCAL_ENDPOINT
from covtrack.common.protocol.faults import FAULT_FIELDS


def zenoh_flags(p, *, lease_default: int | None = LEASE_MS) -> None:
    """The Zenoh flags; ``lease_default=None``: ``--lease-ms`` overrides the scenario's
    ``faults.lease_ms`` (the lease of every process of the run), as ``run`` and ``supervisor``
    use it."""
    p.add_argument("-e", "--connect", action="append", default=None, metavar="ENDPOINT",
                   help=f"Zenoh router endpoint, e.g. {LOCAL_ENDPOINT}")
    p.add_argument("--connect-timeout-ms", type=int, default=CONNECT_TIMEOUT_MS,
                   help="keep retrying the router this long before giving up (> 0)")
    p.add_argument("--lease-ms", type=int, default=lease_default,
                   help="Zenoh lease: a hung process is seen gone after about this long"
                        + ("" if lease_default is not None else
                           "; sets faults.lease_ms (every process of the run)"))
    p.add_argument("--zenoh-config", default=None, metavar="FILE",
                   help="JSON5 Zenoh config whose TLS / authentication sections are added")


# (flag, [faults] key, type, help): the link faults from their one definition, then the rest
FAULT_FLAGS = (*((f.flag, f.name, f.type, f"{f.help}; allowed {f.range_text()}")
                 for f in FAULT_FIELDS),
               ("--fault-seed", "seed", int, "seed of every fault draw"),
               ("--policy", "policy", str, "what to do with a lost process: respawn | drop"),
               ("--chaos-kill", "chaos_kill_prob", float, "per-step probability to kill an agent"),
               ("--delivery", "delivery", str, "data plane: reliable | best-effort (lost and "
                                               "late beacons, targets, rects change the run)"),
               ("--deadline-ms", "deadline_ms", float, "best effort: a data message whose drawn "
                                                       "latency exceeds this is late; 0 = none"),
               ("--max-age-steps", "max_age_steps", int,
                "best effort: reuse a missing message's last copy this many steps old; 0 = never"))


def fault_flags(p) -> None:
    g = p.add_argument_group("faults (override the scenario's [faults] table)")
    for flag, key, typ, text in FAULT_FLAGS:
        g.add_argument(flag, dest=f"fault_{key}", type=typ, default=None, help=text)
    g.add_argument("--kill", action="append", default=[], metavar="KIND:ID@step:K",
                   help="SIGKILL a process during a step, e.g. agent:3@step:10 (repeatable)")


def fault_overrides(args) -> list[str]:
    """The --set items equivalent to the fault flags given on the command line."""
    out = []
    for _flag, key, typ, _text in FAULT_FLAGS:
        v = getattr(args, f"fault_{key}")
        if v is not None:
            out.append(f"faults.{key}={v!r}" if typ is not str else f'faults.{key}="{v}"')
    if args.kill:
        out.append("faults.kill=[" + ", ".join(f'"{k}"' for k in args.kill) + "]")
    return [*out, *lease_override(args)]


def lease_override(args) -> list[str]:
    """``--lease-ms`` of ``run`` and ``supervisor`` as the ``--set`` item it stands for."""
    return [] if args.lease_ms is None else [f"faults.lease_ms={args.lease_ms}"]


def add_run(sub) -> None:
    p = sub.add_parser("run", help="run a scenario (distributed by default)")
    p.add_argument("scenario", help="scenario TOML file (see scenarios/)")
    p.add_argument("--centralized", action="store_true", help="run in one process (reference)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario key, e.g. --set agents.sensing_radius_m=2.5")
    p.add_argument("--out", default="runs", help="parent folder of run directories")
    p.add_argument("--run-id", default=None, help="run directory name (default: name-time-hex)")
    p.add_argument("--rerun", default=None, choices=["file", "spawn", "serve", "connect", "off"],
                   help="where the Rerun recording goes (default: recording.rrd in the run if "
                        "rerun-sdk is installed, else none)")
    p.add_argument("--rerun-connect", default=None, metavar="URL", help="viewer URL for connect")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--step-timeout", type=float, default=60.0, metavar="S",
                   help="abort if a step does not complete in S seconds (fault detection; "
                        "finite, > 0, at most 86400)")
    low_latency_flag(p)
    zenoh_flags(p, lease_default=None)
    fault_flags(p)


def low_latency_flag(p) -> None:
    g = p.add_mutually_exclusive_group()
    g.add_argument("--low-latency", dest="low_latency", action="store_const", const=True,
                   default="auto",
                   help="keep the CPUs out of slow idle states during the run (Linux PM QoS, "
                        "/dev/cpu_dma_latency, usually root; costs power), or fail; default: "
                        "do it when this machine allows it")
    g.add_argument("--no-low-latency", dest="low_latency", action="store_const", const=False,
                   help="never ask for it")


def add_compare(sub) -> None:
    p = sub.add_parser("compare", help="compare two run directories step by step")
    p.add_argument("run_a")
    p.add_argument("run_b")
    p.add_argument("--tol", type=float, default=1e-9, help="position tolerance [m]")
