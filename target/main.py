"""The aerial-robot process: sends its position o_t(k) when the supervisor prepares step k.

Its trajectory is a pure function of k and the scenario (``common.control.trajectories``); with the
importance-function strategy every live agent gets it too.  Imports stay light (no numpy, scipy
or networkx): zenoh, msgpack and the standard library.
"""

from __future__ import annotations

from dataclasses import dataclass

from covtrack.common.control import trajectories as tj
from covtrack.common.protocol import messages as m
from covtrack.common.protocol.link import ATTEMPTS_PER_STEP
from covtrack.common.scenario.schema import load
from covtrack.runtime.loop import serve
from covtrack.runtime.transport import Delivery, open_transport


@dataclass(frozen=True, slots=True)
class TargetConfig:
    run_id: str
    target_id: int
    scenario: str
    parent: int | None = None


def main(cfg: TargetConfig, zenoh_config) -> str:
    """Run target ``cfg.target_id`` until the run stops; returns why it stopped."""
    sc = load(cfg.scenario)
    if sc.targets is None or not 0 <= cfg.target_id < sc.n_targets:
        raise ValueError(f"{cfg.scenario}: no target {cfg.target_id} (it has {sc.n_targets})")
    f, mo = sc.targets.formation, sc.targets.motion
    tid = cfg.target_id
    to_agents = sc.tracking.method == "importance"
    with open_transport(zenoh_config, cfg.run_id, ("target", tid), sc) as tr:

        def handle(d: Delivery) -> None:
            if not isinstance(d.msg, m.StepPrepare) or d.src != ("supervisor", 0):
                tr.counters["unexpected"] += 1
                return
            # keep the previous step's streams: the supervisor asks for o(k+1) while step k
            # runs, and with importance functions the agents may still need o(k) resent
            tr.advance(d.round - ATTEMPTS_PER_STEP)
            msg = m.TargetPos(d.msg.step, tid, tj.position(f, mo, tid, d.msg.step))
            tr.send(d.round, ("supervisor", 0), msg)
            for j in d.msg.live if to_agents else ():
                tr.send(d.round, ("agent", j), msg)

        return serve(tr, handle, parent=cfg.parent)
