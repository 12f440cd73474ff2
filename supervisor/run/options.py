"""``RunOptions``: how a run is carried out, as one object from the CLI and the API to the runners.

The scenario says *what* runs; these say *how*: where the recording goes, the progress bar, and
for a distributed run the router, the timeouts, the Zenoh config, low latency and access.
``covtrack run``'s flags build one (``supervisor.cli``), ``covtrack.simulate``'s keyword
arguments build the same (``covtrack.api``), and ``run_centralized`` / ``run_distributed``
(``supervisor.run.central``, ``supervisor.run.launch``) take it.  A centralised run reads only
``rerun``, ``rerun_url``, ``progress``, ``plots`` and ``ros2``.

``FAULT_FLAGS`` is the other half of ``covtrack run``'s flags: those that override a
``[faults]`` key of the scenario (``supervisor.cli_args`` makes them flags, ``covtrack.api``
keyword arguments of the same names).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

from covtrack.common.defaults import CONNECT_TIMEOUT_MS
from covtrack.common.protocol.barrier import Timeouts
from covtrack.common.protocol.faults import FAULT_FIELDS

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


@dataclass(frozen=True)
class RunOptions:
    """The flags of ``covtrack run`` other than the scenario's (each field names its flag).

    rerun: ``--rerun`` (None: ``recording.rrd`` in the run if rerun-sdk is installed, else none);
    rerun_url: ``--rerun-connect``; progress: not ``--no-progress``;
    connect: ``--connect``, the router of a distributed run (None: one started for it);
    timeouts: the barrier's timeouts (``--step-timeout`` is ``Timeouts(step_s=S)``; None: the
    defaults); connect_timeout_ms: ``--connect-timeout-ms``; zenoh_config_file:
    ``--zenoh-config``; low_latency: ``--low-latency`` (True, False or ``"auto"``); open_run:
    ``--open``; secret_file: ``--secret-file``; plots: figures at the end of the run
    (False: none, as ``COVTRACK_PLOTS=off``; a run kept in memory draws none); ros2: ``--ros2``,
    every step mirrored on ROS 2 topics in either mode (docs/ros2.md; needs the ``ros2`` extra).
    """

    rerun: str | None = None
    rerun_url: str | None = None
    progress: bool = True
    connect: str | None = None
    timeouts: Timeouts | None = None
    connect_timeout_ms: int = CONNECT_TIMEOUT_MS
    zenoh_config_file: str | None = None
    low_latency: bool | str = False
    open_run: bool = False
    secret_file: str | None = None
    plots: bool = True
    ros2: bool = False

    @classmethod
    def of(cls, options: RunOptions | None, **given) -> RunOptions:
        """``options`` with the fields ``given`` replaced (None: the defaults); TypeError
        naming a keyword that is no field."""
        base = options if options is not None else cls()
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(given) - names)
        if unknown:
            raise TypeError(f"unexpected keyword argument {unknown[0]!r} (RunOptions fields: "
                            f"{', '.join(sorted(names))})")
        return cls(**{**{n: getattr(base, n) for n in names}, **given})
