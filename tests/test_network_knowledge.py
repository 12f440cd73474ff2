"""The network information model: no message carries what its sender could not know.

Every message of an in-memory distributed run (``tests.support.system``) is checked against
what its sender knows under the model, recomputed here from the centralised records by brute
force (``math.hypot``, networkx), not with the code under test:

- the supervisor sends only ``StepPrepare`` (no roster), ``StepStart`` (no boundary agent, and
  as targets, links and roster only what the radio medium links the agent with, its own pose),
  ``TargetRange`` (the agents within range of that target) and ``Stop``; never ``Rect``;
- a target sends only its own position, to the supervisor and to the agents within range;
- an agent sends its own belief to agents within range, GHS to agents within range, ``Info``
  over the tree links of the step carrying exactly what its side of the tree heard (going up)
  or what the whole tree heard (coming down), and ``Done`` to the supervisor only.
"""

from __future__ import annotations

import math

import networkx as nx
import pytest

from covtrack.common.control.lloyd import Params, believed_position
from covtrack.common.protocol import messages as m
from covtrack.common.types import SUPERVISOR
from tests.support.system import System, Wire, central
from tests.test_network_info import IMPORTANCE, PARTLY

MARGIN = 1e-9  # the medium's relative margin (a superset of the receivers' own test)


class World:
    """What the model lets each process know at each step, from the reference records."""

    def __init__(self, sc):
        self.params, self.records = Params.from_scenario(sc), central(sc)
        self.r = self.params.comm_radius

    def step(self, k: int):
        rec = self.records[k]
        b = {a["id"]: believed_position(tuple(a["pos"]), self.params, k, a["id"])
             for a in rec["agents"]}
        o = {t["id"]: tuple(t["pos"]) for t in rec["targets"]}
        tree = nx.Graph()
        tree.add_nodes_from(b)
        tree.add_edges_from(map(tuple, rec["mst_edges"]))
        return rec, b, o, tree

    def near(self, p, q, margin: float = MARGIN) -> bool:
        return math.hypot(p[0] - q[0], p[1] - q[1]) <= self.r * (1.0 + margin)

    def knows(self, b, o, agents) -> tuple[tuple, dict]:
        """Q and the targets of a set of agents: their beliefs and the targets each heard
        itself (within r of its belief, the radio test)."""
        heard = {t: o[t] for i in agents for t in o if self.near(b[i], o[t], 0.0)}
        pts = [b[i] for i in agents] + list(heard.values())
        xs, ys = [p[0] for p in pts], [p[1] for p in pts]
        return (min(xs), max(xs), min(ys), max(ys)), heard


def _check_supervisor(w: World, k, b, o, rec, dst, msg) -> None:
    assert not isinstance(msg, m.Rect), "the supervisor sent Q(k)"
    if isinstance(msg, m.StepPrepare):
        assert msg.live == (), "a roster to a target"
    elif isinstance(msg, m.StepStart):
        i = dst[1]
        assert msg.boundary == (), "the supervisor named boundary agents"
        assert set(msg.targets) == {t for t in o if w.near(b[i], o[t])}, "targets out of range"
        assert set(msg.in_range) == {j for j in b if j != i and w.near(b[i], b[j])}
        assert set(msg.live) <= {i, *msg.in_range}, "a roster beyond the radio"
        pos = next(a["pos"] for a in rec["agents"] if a["id"] == i)
        assert msg.pose is None or list(msg.pose[:2]) == pos, "a pose not its own"
    elif isinstance(msg, m.TargetRange):
        assert set(msg.agents) == {i for i in b if w.near(b[i], o[dst[1]])}
    else:
        assert isinstance(msg, m.Stop), msg.KIND


def _check_agent(w: World, b, o, tree, src, dst, msg) -> None:
    i = src[1]
    if isinstance(msg, m.Done):
        assert dst == SUPERVISOR
        return
    assert dst[0] == "agent" and w.near(b[i], b[dst[1]]), f"{msg.KIND} beyond the radio"
    if isinstance(msg, m.AgentPos):
        assert msg.pos == b[i]
    elif isinstance(msg, m.Info):
        j = dst[1]
        assert tree.has_edge(i, j), "Info off the tree"
        if msg.final:  # coming down: the whole tree's union, which i has by then
            side = nx.node_connected_component(tree, i)
        else:  # going up: what i's side of the link (i, j) heard
            cut = tree.copy()
            cut.remove_edge(i, j)
            side = nx.node_connected_component(cut, i)
        rect, heard = w.knows(b, o, side)
        assert msg.rect == pytest.approx(rect, abs=0.0)
        assert dict(zip(msg.target_ids, msg.target_pos, strict=True)) == heard
    else:
        assert isinstance(msg, m.Ghs), msg.KIND


@pytest.mark.parametrize("name", ["partly", "importance"])
def test_no_message_carries_what_its_sender_could_not_know(name):
    sc = {"partly": PARTLY, "importance": IMPORTANCE}[name]
    w, system = World(sc), System(sc, seed=2, link_sigma=2.0)
    system.run()
    kinds = set()
    for src, dst, wire in system.net.run().deliveries:
        if not isinstance(wire, Wire):  # liveliness and the barrier's timer
            continue
        msg, (kind_src, sid) = wire.msg, src
        kinds.add((src[0], msg.KIND))
        rec, b, o, tree = w.step(msg.step)
        if src == SUPERVISOR:
            _check_supervisor(w, msg.step, b, o, rec, dst, msg)
        elif kind_src == "target":
            assert isinstance(msg, m.TargetPos) and msg.target_id == sid
            assert msg.pos == o[sid], "a target sent a position not its own"
            assert dst == SUPERVISOR or w.near(b[dst[1]], o[sid]), "TargetPos beyond range"
        else:
            _check_agent(w, b, o, tree, src, dst, msg)
    # the premise: every kind of the model was seen, so each rule above was exercised
    assert {("agent", "Info"), ("agent", "AgentPos"), ("target", "TargetPos"),
            ("supervisor", "TargetRange"), ("supervisor", "StepStart")} <= kinds
