"""What the supervisor sends when step k starts, in each information model (a pure function).

Service model (the default; the paper's aerial service): the supervisor knows every position, so
it computes Q(k) and the boundary agents (``centralized.step_rect``) and sends ``StepStart(k)``
to every live agent, naming the boundary agents and every live target, and ``Rect(k)`` to the
boundary agents only; with importance functions the targets send their positions to every agent.

Network model (``tracking.information = "network"``): the supervisor only simulates the radio
medium.  ``StepStart(k)`` names no boundary agent and, as ``targets``, the targets within the
agent's radio range (``medium.target_range``) and, as ``live``, only the agent and those its
radio reaches (no roster of the team: the agent hears of nobody else); ``TargetRange(k,
agents)`` tells each target the agents its radio reaches, and the target sends them its
position.  No ``Rect``: the agents gather Q(k) over their tree
(``common.protocol.convergecast``).

In both, ``StepStart.in_range`` is the radio medium's agent links (``medium.in_range``).  With
best-effort delivery a ``Rect`` the channel drops is not sent (``common.protocol.channel``).
"""

from __future__ import annotations

from collections.abc import Mapping

from covtrack.common.centralized import step_rect
from covtrack.common.control.lloyd import Params, Rect, uses_network
from covtrack.common.protocol import messages as m
from covtrack.common.protocol.channel import passes
from covtrack.common.protocol.medium import in_range, target_range
from covtrack.common.types import SUPERVISOR, Addr, Point


def start_messages(params: Params, positions: Mapping[int, Point], targets: Mapping[int, Point],
                   k: int) -> tuple[Rect | None, tuple[int, ...], list[tuple[Addr, m.Message]]]:
    """(Q(k) or None, boundary agents, messages) for step k from the true positions p(k) of the
    live agents and o(k) of the live targets, by id."""
    live = tuple(sorted(positions))
    reach = in_range(positions, params, k)
    if uses_network(params):
        heard, listeners = target_range(positions, targets, params, k)
        out: list[tuple[Addr, m.Message]] = [
            (("agent", i), m.StepStart(k, (), tuple(sorted((i, *reach[i]))), heard[i], reach[i]))
            for i in live]
        out += [(("target", t), m.TargetRange(k, agents))
                for t, agents in listeners.items() if agents]
        return None, (), out
    rect, boundary = step_rect(params, positions, [targets[t] for t in sorted(targets)])
    tids = tuple(sorted(targets))
    out = [(("agent", i), m.StepStart(k, tuple(boundary), live, tids, reach[i])) for i in live]
    out += [(("agent", i), m.Rect(k, rect)) for i in boundary  # best effort: if it arrives
            if passes(params.channel, k, SUPERVISOR, ("agent", i), "Rect")]
    return rect, tuple(boundary), out
