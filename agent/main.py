"""The ground-robot process: a thin Zenoh shell around ``common.protocol.agent.AgentProtocol``.

Callbacks only enqueue (``runtime.bus``); this loop owns the protocol state, feeds it every
message the link layer delivers (``runtime.transport``) and sends what it returns.  The
process exits on ``Stop``, when the supervisor's liveliness token vanishes after having been
seen, or on SIGTERM / SIGINT (``runtime.loop.serve``).
"""

from __future__ import annotations

import dataclasses
import sys
from dataclasses import dataclass

from covtrack.common.control.lloyd import Params
from covtrack.common.protocol import messages as m
from covtrack.common.protocol.agent import AgentProtocol, sender_ok
from covtrack.common.scenario.schema import load
from covtrack.runtime.loop import serve
from covtrack.runtime.transport import Delivery, open_transport


@dataclass(frozen=True, slots=True)
class AgentConfig:
    run_id: str
    agent_id: int
    scenario: str  # the run's scenario.toml (every default filled in)
    start: tuple[float, float] | None = None  # respawn / resume: start here, not the scenario's
    start_heading: float = 0.0
    parent: int | None = None  # exit if this parent process dies


def main(cfg: AgentConfig, zenoh_config) -> str:
    """Run agent ``cfg.agent_id`` until the run stops; returns why it stopped."""
    sc = load(cfg.scenario, check_layout=False)  # the supervisor checked the layout
    params = Params.from_scenario(sc)
    start = cfg.start or tuple(sc.agents.positions[cfg.agent_id])
    proto = AgentProtocol(cfg.agent_id, start, params, cfg.start_heading)
    with open_transport(zenoh_config, cfg.run_id, ("agent", cfg.agent_id), sc) as tr:

        def handle(d: Delivery) -> None:
            if not sender_ok(d.src, d.msg):
                proto.counters["wrong_sender"] += 1
                return
            outs = proto.handle(d.round, d.msg)
            tr.advance(proto.round)
            for s in outs:
                msg = s.msg
                if isinstance(msg, m.Done):
                    msg = dataclasses.replace(msg, counters={**msg.counters,
                                                             **tr.all_counters()})
                tr.send(proto.round, s.dst, msg)

        why = serve(tr, handle, parent=cfg.parent)
        print(f"agent {cfg.agent_id}: {why}; {proto.status()}; counters "
              f"{dict(proto.counters)} link {tr.all_counters()}", file=sys.stderr)
        return why
