"""The barrier's plain state types: its timeouts, the run's fault events, its phases.

Re-exported by ``common.protocol.barrier`` (their home for importers).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum


@dataclass
class Timeouts:
    """Seconds the shell waits: for processes to appear, for one phase of a step, for more
    processes to vanish after a first one (one host going down takes all its processes)."""

    startup_s: float = 60.0
    step_s: float = 60.0
    gather_s: float = 0.5


@dataclass
class Events:
    lost: list[dict] = field(default_factory=list)  # {"process": "agent:3", "time": at}
    dropped: list[dict] = field(default_factory=list)  # {"process": "agent:3", "step": k}
    redone_steps: int = 0
    # filled by the shell (supervisor.run.fault_record): {"process", "step", ...} per respawn;
    # {"cause", "step", "duration_s", ...} per outage of the supervisor's router connection
    respawned: list[dict] = field(default_factory=list)
    outages: list[dict] = field(default_factory=list)


class Phase(Enum):
    WAITING = "waiting for processes"
    TARGETS = "waiting for TargetPos"
    DONES = "waiting for Done"
    GATHERING = "gathering lost processes"
    ENDED = "ended"
