"""The step protocol of a target (aerial robot), as a pure state machine.

``TargetProtocol.handle(src, round, msg) -> list[Send]``: the supervisor's ``StepPrepare(k,
live)`` is answered, in the same round, with ``TargetPos(k, t, o_t(k))`` to the supervisor and,
with importance functions (paper Algorithm 3: the agents' density is centred on the targets),
to every agent in ``live``.  In the network information model the agents get it only from
``TargetRange(k, agents)``, sent by the supervisor as the radio medium once it knows who is
within range: the reply goes to those agents alone.  The trajectory is a pure function of k
and the scenario (``common.control.trajectories``), so a target has no state and a restarted
one needs none.
With best-effort delivery a ``TargetPos`` to an agent that the channel drops is not sent
(``common.protocol.channel``; counted).  Anything else is counted and dropped.  Imports stay
light (no numpy): the target process uses this module.
"""

from __future__ import annotations

from collections import Counter

from covtrack.common.control import trajectories as tj
from covtrack.common.protocol import messages as m
from covtrack.common.protocol.actions import Send
from covtrack.common.protocol.channel import Channel
from covtrack.common.scenario.schema import Scenario
from covtrack.common.types import SUPERVISOR, Addr


class TargetProtocol:
    """Target t's side of the step protocol."""

    def __init__(self, target_id: int, formation: tj.Formation, motion: tj.Motion,
                 to_agents: bool, channel: Channel | None = None):
        self.id, self.formation, self.motion = target_id, formation, motion
        self.to_agents, self.channel = to_agents, channel
        self.counters: Counter[str] = Counter()

    @classmethod
    def from_scenario(cls, sc: Scenario, target_id: int) -> TargetProtocol:
        if sc.targets is None or not 0 <= target_id < sc.n_targets:
            raise ValueError(f"no target {target_id} (it has {sc.n_targets})")
        return cls(target_id, sc.targets.formation, sc.targets.motion,
                   sc.tracking.method == "importance" and sc.tracking.information == "service",
                   Channel.from_spec(sc.faults))

    def handle(self, src: Addr, rnd: int, msg: m.Message) -> list[Send]:
        if not isinstance(msg, m.StepPrepare | m.TargetRange) or src != SUPERVISOR:
            self.counters["unexpected"] += 1
            return []
        pos = tj.position(self.formation, self.motion, self.id, msg.step)
        reply = m.TargetPos(msg.step, self.id, pos)
        if isinstance(msg, m.TargetRange):  # network model: to the agents within radio range
            return [Send(("agent", j), reply, rnd) for j in msg.agents if self._sent(msg.step, j)]
        out = [Send(SUPERVISOR, reply, rnd)]
        return out + [Send(("agent", j), reply, rnd) for j in msg.live
                      if self.to_agents and self._sent(msg.step, j)]

    def _sent(self, step: int, agent: int) -> bool:
        """Best effort: does the channel carry TargetPos to ``agent``?  If not, count it."""
        why = None if self.channel is None else self.channel.why(
            step, ("target", self.id), ("agent", agent), "TargetPos")
        if why is not None:
            self.counters[f"besteffort.{why}.TargetPos"] += 1
        return why is None
