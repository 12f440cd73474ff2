"""The aerial-robot process: publishes its position o_t(k) when the supervisor prepares step k.

Its trajectory is a pure function of k and the scenario (``common.trajectories``).  Imports stay
light (no numpy, scipy or networkx): zenoh, msgpack and the standard library.
"""

from __future__ import annotations

from dataclasses import dataclass

from common import messages as m
from common import topics
from common import trajectories as tj
from common.scenario import load
from supervisor.bus import Bus, open_session
from supervisor.shell import serve


@dataclass(frozen=True, slots=True)
class TargetConfig:
    run_id: str
    target_id: int
    scenario: str


def main(cfg: TargetConfig, zenoh_config) -> str:
    """Run target ``cfg.target_id`` until the run stops; returns why it stopped."""
    sc = load(cfg.scenario)
    if sc.targets is None or not 0 <= cfg.target_id < sc.n_targets:
        raise ValueError(f"{cfg.scenario}: no target {cfg.target_id} (it has {sc.n_targets})")
    f, mo = sc.targets.formation, sc.targets.motion
    run, tid = cfg.run_id, cfg.target_id

    def handle(msg: m.Message) -> None:
        if isinstance(msg, m.StepPrepare):
            pos = tj.position(f, mo, tid, msg.step)
            bus.publish(topics.target_pos(run, tid), m.TargetPos(msg.step, tid, pos))

    with open_session(zenoh_config) as session, Bus(session, run, n_targets=sc.n_targets) as bus:
        bus.subscribe(topics.ctl_prepare(run))
        bus.subscribe(topics.ctl_stop(run))
        bus.watch_alive()
        bus.declare_alive("target", tid)
        return serve(bus, handle)
