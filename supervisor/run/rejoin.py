"""``covtrack supervisor`` (docker compose, several hosts): lost robots come back by themselves.

The supervisor alone starts no process, so it cannot respawn one; whoever runs the robots can
(compose's restart policy, systemd), and a robot cut off for longer than its lease comes back by
reconnecting.  So with ``faults.policy = "respawn"`` a lost robot is *awaited*: the supervisor
names it on stderr once the losses of that moment are gathered, waits up to
``--process-timeout`` seconds for its liveliness token, and
redoes the step with it; the rejoined agent is told where it stands (``StepStart.pose``).  A
robot that does not come back in time ends the run, naming every process still missing.

Losses are gathered for a quarter of the lease plus 0.5 s: a cut link is seen by the router when
each robot's lease expires, and those expiries spread over one keep-alive interval (lease / 4),
so one cut is one recovery, not one per robot (docs/deployment.md, "When a host drops out").
"""

from __future__ import annotations

import sys

from covtrack.common.protocol.barrier import Timeouts
from covtrack.common.scenario.schema import Scenario
from covtrack.supervisor.run.distributed import Hooks


def rejoin_hooks(wait_s: float) -> Hooks:
    """Name each lost robot the moment it is lost; "respawning" it is waiting for it."""
    def lost(who, step: int) -> None:
        print(f"supervisor: {who[0]}:{who[1]} lost at step {step}; waiting up to {wait_s:g} s "
              "for it to come back (its restart policy, a reconnection)", file=sys.stderr,
              flush=True)

    return Hooks(respawn=lambda who, start, heading: None, lost=lost)


def rejoin_timeouts(sc: Scenario, wait_s: float) -> Timeouts:
    return Timeouts(startup_s=wait_s, gather_s=0.5 + sc.faults.lease_ms / 4000)
