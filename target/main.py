"""The aerial-robot process: a thin Zenoh shell around ``common.protocol.target.TargetProtocol``.

It feeds every message the link layer delivers to the protocol and sends what comes back.
Imports stay light (no numpy, scipy or networkx): zenoh, msgpack and the standard library.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

from covtrack.common.protocol.link import ATTEMPTS_PER_STEP
from covtrack.common.protocol.target import TargetProtocol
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
    sc = load(cfg.scenario, check_layout=False)  # the supervisor checked the layout
    try:
        proto = TargetProtocol.from_scenario(sc, cfg.target_id)
    except ValueError as exc:
        raise ValueError(f"{cfg.scenario}: {exc}") from None
    with open_transport(zenoh_config, cfg.run_id, ("target", cfg.target_id), sc) as tr:

        def handle(d: Delivery) -> None:
            outs = proto.handle(d.src, d.round, d.msg)
            if outs:
                # keep the previous step's streams: the supervisor asks for o(k+1) while step k
                # runs, and with importance functions the agents may still need o(k) resent
                tr.advance(d.round - ATTEMPTS_PER_STEP)
            for s in outs:
                tr.send(s.round, s.dst, s.msg)

        why = serve(tr, handle, parent=cfg.parent)
        print(f"target {cfg.target_id}: {why}; link {tr.all_counters()}", file=sys.stderr)
        return why
