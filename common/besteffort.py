"""The best-effort data plane in the centralised simulator: what each agent received at step k.

The same rules as the agents apply (``common.protocol.agent``): the channel
(``common.protocol.channel``) decides which beacons, target positions and rectangles of the step
arrive; ``common.control.memory.receive`` fills what is missing from each agent's memory; the
tree is Prim's minimum spanning forest of the links whose two current beacons both arrived
(what GHS builds from each agent's own ``channel.mutual``), with the weights both ends agree
on.  Stale beacons enter coverage only.  Pure: no I/O.
"""

from __future__ import annotations

from covtrack.common.control.lloyd import Params, uses_network
from covtrack.common.control.memory import Memory, Received, receive
from covtrack.common.control.pipeline import links, listen
from covtrack.common.geometry.mst import prim, tree_neighbours
from covtrack.common.protocol.channel import mutual, passes
from covtrack.common.protocol.medium import in_range, target_range
from covtrack.common.types import SUPERVISOR, Point


def _wanted(params: Params, positions, targets: list[Point], k: int) -> dict[int, tuple]:
    """By agent, the targets whose ``TargetPos`` it listens to (as ``StepStart.targets``)."""
    if uses_network(params):
        return target_range(positions, dict(enumerate(targets)), params, k)[0]
    everyone = tuple(range(len(targets))) if params.method == "importance" else ()
    return dict.fromkeys(positions, everyone)


def receptions(params: Params, st, belief: dict[int, Point], targets: list[Point],
               rect, boundary) -> dict[int, Received]:
    """By agent: what reached it at step ``st.step`` and what it recalls (``memory.receive``)."""
    k, ch = st.step, params.channel
    reach, wanted = in_range(st.positions, params, k), _wanted(params, st.positions, targets, k)
    bset, out = set(boundary), {}
    for i in sorted(belief):
        me = ("agent", i)
        got = {j: belief[j] for j in reach[i] if passes(ch, k, ("agent", j), me, "AgentPos")}
        tgot = {t: targets[t] for t in wanted[i]
                if passes(ch, k, ("target", t), me, "TargetPos")}
        r = rect if i in bset and passes(ch, k, SUPERVISOR, me, "Rect") else None
        out[i] = receive(st.memory.get(i, Memory()), k, ch.max_age_steps, reach[i], got,
                         wanted_targets=wanted[i], targets=tgot, boundary=i in bset, rect=r,
                         recall_targets=not uses_network(params))
    return out


def receive_all(params: Params, st, belief: dict[int, Point], targets: list[Point]):
    """(heard, tree, views, counts, memory) of step ``st.step``, for ``simulate_step``."""
    from covtrack.common.centralized import _views, step_rect

    rect, boundary = (None, ()) if uses_network(params) else step_rect(params, st.positions,
                                                                       targets)
    rx = receptions(params, st, belief, targets, rect, boundary)
    heard = {i: listen(belief[i], rx[i].beacons.items(), params) for i in rx}
    adj = {i: links(i, belief[i], {j: heard[i][j] for j in sorted(
        mutual(params.channel, st.step, i, rx[i].current) & heard[i].keys())}) for i in rx}
    tree = tree_neighbours(prim(adj))
    if uses_network(params):
        views = _views(params, st.positions, belief, tree, targets,
                       {i: rx[i].targets for i in rx})
    else:
        views = {None: rect, **{i: (rx[i].rect, rx[i].boundary, list(rx[i].targets.values()),
                                    None) for i in rx}}
    counts = {i: (rx[i].missing, rx[i].stale) for i in rx}
    return heard, tree, views, counts, {i: rx[i].memory for i in rx}
