"""Flags and scenario keys that change nothing in the chosen mode: one warning line each.

A centralised run starts no process and sends no message, so the process faults (``--kill`` /
``faults.kill``, ``--chaos-kill`` / ``faults.chaos_kill_prob``, ``--policy`` /
``faults.policy``), the access flags (``--open``, ``--secret-file``), the Zenoh and low-latency
flags (``--connect``, ``--zenoh-config``, ``--low-latency``) and, under reliable delivery, the
link faults (``--loss`` ... ``--reorder``, ``faults.nodes``, ``faults.links``: in a distributed
run they change only its time) change nothing in it.  Replicates of a sweep whose seeds reach
no random draw (``seeds_reach_nothing``) are identical runs.

Each such line is printed on stderr as ``covtrack: warning: ...`` (``announce``) and listed in
summary.json ``warnings`` (the runners pass them to the ``Recorder``; a sweep's in sweep.json).
"""

from __future__ import annotations

import sys
from collections.abc import Iterable

from covtrack.common.protocol.faults import FAULT_FIELDS
from covtrack.common.scenario.schema import FaultSpec, Scenario
from covtrack.supervisor.run.options import RunOptions

_DEFAULT = FaultSpec()
_CENTRAL = "a centralised run"


def centralized_noops(sc: Scenario, opts: RunOptions) -> list[str]:
    """What ``sc`` and ``opts`` ask for that a centralised run of ``sc`` does not do."""
    f = sc.faults
    out = []
    if f.kill:
        out.append(f"--kill / faults.kill {list(f.kill)}: {_CENTRAL} starts no process to kill; "
                   "ignored")
    if f.chaos_kill_prob:
        out.append(f"--chaos-kill / faults.chaos_kill_prob = {f.chaos_kill_prob:g}: {_CENTRAL} "
                   "starts no process to kill; ignored")
    if f.policy != _DEFAULT.policy:
        out.append(f"--policy / faults.policy = {f.policy!r}: {_CENTRAL} loses no process; "
                   "ignored")
    link = [f"faults.{x.name} = {getattr(f, x.name):g}" for x in FAULT_FIELDS
            if getattr(f, x.name)]
    link += [f"faults.{what} ({n})" for what, n in (("nodes", len(f.nodes)),
                                                   ("links", len(f.links))) if n]
    if link and f.delivery == "reliable":
        out.append(f"link faults ({', '.join(link)}) under reliable delivery: they can change "
                   f"only a distributed run's time, nothing in {_CENTRAL} (--delivery "
                   "best-effort makes them change the data); ignored")
    for flag, given in (("--open", opts.open_run), ("--secret-file", opts.secret_file),
                        ("--connect", opts.connect), ("--zenoh-config", opts.zenoh_config_file),
                        ("--low-latency", opts.low_latency is True)):
        if given:
            out.append(f"{flag}: {_CENTRAL} opens no Zenoh session; ignored")
    return out


def seeds_reach_nothing(scenarios: Iterable[Scenario], seed_keys: Iterable[str],
                        distributed: bool) -> bool:
    """True if writing other seeds to ``seed_keys`` changes no run of ``scenarios``: ``run.seed``
    draws only the localisation noise (``agents.noise_std_m`` > 0); ``faults.seed`` the link
    faults that change the data (best-effort delivery) and, distributed, the chaos kills."""
    keys = set(seed_keys)
    for sc in scenarios:
        f = sc.faults
        if "run.seed" in keys and sc.agents.noise_std_m > 0:
            return False
        if "faults.seed" in keys:
            lossy = any(getattr(f, x.name) for x in FAULT_FIELDS) or f.nodes or f.links
            if (f.delivery != "reliable" and lossy) or (distributed and f.chaos_kill_prob):
                return False
    return True


def replicates_warning(n_seeds: int, seed_keys: Iterable[str]) -> str:
    keys = ", ".join(seed_keys)
    return (f"--seeds / replicates.seeds: {n_seeds} seeds written to {keys}, which no random "
            "draw of these scenarios reads (no localisation noise, no link fault under "
            "best-effort delivery): the replicates are identical runs")


def announce(lines: Iterable[str]) -> None:
    """One ``covtrack: warning: ...`` line on stderr per line."""
    for line in lines:
        print(f"covtrack: warning: {line}", file=sys.stderr, flush=True)
