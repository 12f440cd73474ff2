"""The ground-robot process: a thin Zenoh shell around ``common.protocol.AgentProtocol``.

Callbacks only enqueue (``supervisor.bus.Bus``); this loop owns the protocol state, feeds it each
message and publishes what it returns.  The process exits on ``Stop``, when the supervisor's
liveliness token vanishes after having been seen (so no orphan survives a dead supervisor), or on
SIGTERM / SIGINT.
"""

from __future__ import annotations

import dataclasses
import sys
from dataclasses import dataclass

from common import messages as m
from common import topics
from common.lloyd import Params
from common.protocol import AgentProtocol, Send
from common.scenario import load
from supervisor.bus import Bus, open_session
from supervisor.shell import serve


@dataclass(frozen=True, slots=True)
class AgentConfig:
    run_id: str
    agent_id: int
    scenario: str  # the run's scenario.toml (every default filled in)
    start: tuple[float, float] | None = None  # respawn: start here instead of the scenario
    start_heading: float = 0.0


def _key(run: str, agent_id: int, send: Send) -> str:
    if send.channel == "beacon":
        return topics.beacon(run, agent_id)
    if send.channel == "inbox":
        return topics.inbox(run, "agent", send.to)
    if send.channel == "done":
        return topics.done(run, agent_id)
    raise ValueError(f"agent cannot send on channel {send.channel!r}")


def _subscribe(bus: Bus, run: str, cfg: AgentConfig, importance: bool) -> None:
    bus.subscribe(topics.ctl_start(run))
    bus.subscribe(topics.ctl_stop(run))
    bus.subscribe(topics.beacon_all(run))
    bus.subscribe(topics.inbox(run, "agent", cfg.agent_id))
    if importance:
        bus.subscribe(topics.target_pos_all(run))
    bus.watch_alive()
    bus.declare_alive("agent", cfg.agent_id)


def _publish(bus: Bus, run: str, cfg: AgentConfig, outs: list[Send]) -> None:
    for send in outs:
        msg = send.msg
        if isinstance(msg, m.Done):
            msg = dataclasses.replace(msg, counters={**msg.counters, **bus.counters()})
        bus.publish(_key(run, cfg.agent_id, send), msg)


def main(cfg: AgentConfig, zenoh_config) -> str:
    """Run agent ``cfg.agent_id`` until the run stops; returns why it stopped."""
    sc = load(cfg.scenario)
    params = Params.from_scenario(sc)
    start = cfg.start or tuple(sc.agents.positions[cfg.agent_id])
    proto = AgentProtocol(cfg.agent_id, start, params, sc.n_targets, cfg.start_heading)
    run = cfg.run_id
    with open_session(zenoh_config) as session, Bus(
        session, run, n_agents=sc.n_agents, n_targets=sc.n_targets
    ) as bus:
        _subscribe(bus, run, cfg, params.method == "importance")
        why = serve(bus, lambda msg: _publish(bus, run, cfg, proto.handle(msg)))
        print(f"agent {cfg.agent_id}: {why} at step {proto.step} (done {proto.done_step}); "
              f"counters {dict(proto.counters)} bus {bus.counters()} "
              f"{proto.status()}", file=sys.stderr)
        return why
