"""Tests for common.protocol.ghs: GHS builds networkx's minimum spanning forest under seeded
schedules.

A failing run prints its case and seed; `run_case(adj, seed, schedule)` replays it exactly.
"""

from __future__ import annotations

import ast
import itertools
import math
import random
from collections import Counter
from pathlib import Path

import msgpack
import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from covtrack.common.geometry.mst import disk_graph
from covtrack.common.protocol import ghs, ghs_messages, ghs_rng
from covtrack.common.protocol.ghs import GhsNode, Outgoing, State, decode, encode
from tests.support import asyncnet
from tests.support.asyncnet import Trace, run

COMM_RADIUS_M = 6.0  # base setup: r = 2 s, s = 3 m
# (wake-up mode, link latency sigma, wake-up spread): every node wakes, a random subset wakes,
# exactly one node per component wakes (the others wake on their first message)
SCHEDULES = [("all", 1.0, 1.0), ("some", 2.0, 5.0), ("one", 0.5, 0.0)]

Adj = dict[int, dict[int, ghs.Weight]]


# -- graphs -----------------------------------------------------------------------------------

def geometric(n: int, rng: np.random.Generator) -> Adj:
    """Base-setup density: n points uniform in a square of side 3*sqrt(n) m, r = 6 m."""
    pts = rng.uniform(0.0, 3.0 * math.sqrt(n), size=(n, 2))
    return disk_graph({i: (float(x), float(y)) for i, (x, y) in enumerate(pts)}, COMM_RADIUS_M)


def from_edges(n: int, dist: dict[tuple[int, int], float]) -> Adj:
    adj: Adj = {i: {} for i in range(n)}
    for (i, j), d in dist.items():
        adj[i][j] = adj[j][i] = (d, min(i, j), max(i, j))
    return adj


def sweep_size(case: int) -> int:
    """Mostly small graphs, some medium, every 25th case large (N = 1...200)."""
    if case % 25 == 0:
        return 200 - (case * 37) % 101
    if case % 25 < 5:
        return 30 + (case * 13) % 70
    return 1 + case % 30


def to_nx(adj: Adj) -> nx.Graph:
    """Weights replaced by their rank: an order-preserving, tie-free key for networkx."""
    g = nx.Graph()
    g.add_nodes_from(adj)
    weights = sorted({w for nbrs in adj.values() for w in nbrs.values()})
    g.add_weighted_edges_from((w[1], w[2], rank) for rank, w in enumerate(weights))
    return g


def message_bound(adj: Adj) -> float:
    n, e = len(adj), sum(map(len, adj.values())) // 2
    return 5 * n * math.log2(n) + 2 * e


# -- one run and its checks ------------------------------------------------------------------

def wake_set(g: nx.Graph, mode: str, rng: random.Random) -> list[int]:
    if mode == "all":
        return sorted(g)
    wake = {i for i in g if mode == "some" and rng.random() < 0.3}
    for comp in nx.connected_components(g):
        if not wake & comp:
            wake.add(rng.choice(sorted(comp)))
    return sorted(wake)


class Watched(GhsNode):
    """A GhsNode that keeps its tree links as they were when it first was ``settled`` (what an
    agent reports in Done), and whether the Halt had reached it by then."""

    settled_tree: list[int] | None = None
    settled_before_halt = False

    def start(self) -> list[Outgoing]:
        return self._watch(super().start())

    def handle(self, src: int, msg: ghs.Message) -> list[Outgoing]:
        return self._watch(super().handle(src, msg))

    def _watch(self, out: list[Outgoing]) -> list[Outgoing]:
        if self.settled_tree is None and self.settled:
            self.settled_tree, self.settled_before_halt = self.tree_neighbours, not self.halted
        return out


def run_case(adj: Adj, seed: int, schedule: int = 0, step: int = 0, total: bool = False,
             g: nx.Graph | None = None):
    """Fresh nodes, one seeded schedule; deterministic in (adj, seed, schedule, step, total).
    ``total``: every node is told the graph's node count (the early halt), as agents are.
    ``g``: ``to_nx(adj)`` if the caller has it."""
    mode, sigma, spread = SCHEDULES[schedule]
    nodes = {i: Watched(i, step, adj[i], len(adj) if total else None) for i in adj}
    wake = wake_set(to_nx(adj) if g is None else g, mode, random.Random(seed))
    return nodes, run(nodes, seed, wake, link_sigma=sigma, wake_spread=spread)


def nx_mst(adj: Adj) -> set[tuple[int, int]]:
    """networkx's minimum spanning forest of ``adj``, as sorted id pairs."""
    return {tuple(sorted(e)) for e in nx.minimum_spanning_tree(to_nx(adj)).edges}


def check_run(adj: Adj, nodes: dict[int, GhsNode], trace: Trace, where: str,
              reference: Adj | None = None, *, g: nx.Graph | None = None,
              mst: set[tuple[int, int]] | None = None) -> None:
    """The run over ``adj`` is right; its tree is networkx's MST of ``reference`` (default
    ``adj``: the pruned graph's runs are checked against the full graph's tree).  ``g``,
    ``mst``: ``to_nx(adj)`` and ``nx_mst(reference or adj)``, if the caller has them."""
    g = to_nx(adj) if g is None else g
    assert all(nd.settled for nd in nodes.values()), f"a node did not settle: {where}"
    settled = {i: nd.settled_tree for i, nd in nodes.items()}  # what each agent reports
    assert settled == {i: nd.tree_neighbours for i, nd in nodes.items()}, \
        f"a node settled on links that are not its final tree links: {where}"
    assert not any(nd.deferred for nd in nodes.values()), f"deferred messages left: {where}"
    links = {(i, j) for i, nd in nodes.items() for j in nd.tree_neighbours}
    assert all((j, i) in links for i, j in links), f"ends of a link disagree: {where}"
    mst = nx_mst(reference or adj) if mst is None else mst
    assert {(i, j) for i, j in links if i < j} == mst, f"tree differs from networkx: {where}"
    assert trace.messages <= message_bound(adj), f"{trace.messages} messages: {where}"
    # the two core nodes of each component halt; only an early halt is broadcast (over the
    # whole graph: its count is every node), once on each tree edge but the core edge
    early, halted = any(nd.early for nd in nodes.values()), {i for i in nodes if nodes[i].halted}
    cores = [len(halted & c) for c in nx.connected_components(g)]
    assert halted == set(nodes) if early else cores == [min(len(c), 2) for c in
                                                      nx.connected_components(g)], where
    assert trace.sent_by_type.get("Halt", 0) == (max(len(adj) - 2, 0) if early else 0), where
    sent = sum((nd.sent for nd in nodes.values()), Counter())
    received = sum((nd.received for nd in nodes.values()), Counter())
    assert sent == received == Counter(trace.sent_by_type), where


def check_all_schedules(adj: Adj, label: str, seed: int, reference: Adj | None = None) -> Counter:
    """Every schedule, without and with the node count; the waits, and ``early``: the runs
    that ended in an early halt."""
    deferrals: Counter = Counter()
    g, mst = to_nx(adj), nx_mst(reference or adj)  # the same for every schedule
    for schedule, total in itertools.product(range(len(SCHEDULES)), (False, True)):
        nodes, trace = run_case(adj, seed + schedule, schedule, total=total, g=g)
        check_run(adj, nodes, trace, f"{label}, replay: run_case(adj, {seed + schedule}, "
                                     f"{schedule}, total={total})", reference, g=g, mst=mst)
        deferrals += sum((nd.deferrals for nd in nodes.values()), Counter())
        deferrals["early"] += any(nd.early for nd in nodes.values())
        deferrals["settled before the Halt"] += sum(nd.settled_before_halt for nd in
                                                    nodes.values())
        assert total or not any(nd.early for nd in nodes.values())
    return deferrals


# -- the sweep: 1000 random geometric graphs x 3 schedules -------------------------------------
# The default run takes the first 300 graphs; ``make test-slow`` the other 700.

@pytest.mark.parametrize("batch", [*range(3), *(pytest.param(b, marks=pytest.mark.slow)
                                              for b in range(3, 10))])
def test_random_geometric_graphs_give_networkx_mst(batch):
    deferrals: Counter = Counter()
    for case in range(100 * batch, 100 * batch + 100):
        adj = geometric(sweep_size(case), np.random.default_rng(case))
        label = f"case {case} (geometric(sweep_size({case}), default_rng({case})))"
        deferrals += check_all_schedules(adj, label, seed=10 * case)
    # the three waits of the paper all happened within the batch, and early halts
    assert deferrals["Connect"] > 0 and deferrals["Test"] > 0 and deferrals["Report"] > 0
    assert deferrals["early"] > 0 and deferrals["settled before the Halt"] > 0


# -- GHS over the relative neighbourhood graph (what the agents run, common.protocol.ghs_rng) --

def point_set(case: int) -> dict[int, tuple[float, float]]:
    """Positions with many ties or none: the swarm's block (2.5 m grid), a 3 m grid (links of
    exactly r = 6 m), a triangular lattice (equilateral triangles), a grid with holes, small
    integer coordinates, uniform points; ids shuffled so the id order breaks ties variously."""
    rng = np.random.default_rng(case)
    n = 1 + (case * 7) % 60 if case % 10 else 100 + (case * 11) % 101
    side = math.ceil(math.sqrt(n))
    kind = case % 6
    if kind == 0:
        pts = [(2.5 * (a % side), 2.5 * (a // side)) for a in range(n)]
    elif kind == 1:
        pts = [(3.0 * (a % side), 3.0 * (a // side)) for a in range(n)]
    elif kind == 2:
        pts = [(3.0 * (a % side) + 1.5 * (a // side % 2), 3.0 * math.sqrt(0.75) * (a // side))
               for a in range(n)]
    elif kind == 3:
        cells = rng.permutation(2 * n)[:n]
        pts = [(2.5 * float(c % (2 * side)), 2.5 * float(c // (2 * side))) for c in cells]
    elif kind == 4:
        pts = [tuple(map(float, rng.integers(0, 2 * side + 1, size=2))) for _ in range(n)]
    else:
        pts = [tuple(map(float, p)) for p in rng.uniform(0.0, 3.0 * math.sqrt(n), size=(n, 2))]
    ids = rng.permutation(n).tolist()
    return {ids[a]: p for a, p in enumerate(pts)}


def pruned(pts: dict[int, tuple[float, float]], full: Adj) -> Adj:
    """Every node's RNG links, each node deciding from its own links and neighbours' positions."""
    return {i: ghs_rng.rng_links(full[i], {j: pts[j] for j in full[i]}) for i in full}


@pytest.mark.parametrize("batch", range(4))
def test_ghs_over_the_rng_gives_the_full_graphs_mst(batch):
    for case in range(40 * batch, 40 * batch + 40):
        pts = point_set(case)
        full = disk_graph(pts, COMM_RADIUS_M)
        check_all_schedules(pruned(pts, full), f"case {case} (pruned(point_set({case}), ...))",
                            seed=7 * case, reference=full)


# -- structured families ---------------------------------------------------------------------

def family(name: str, n: int, rng: np.random.Generator) -> Adj:
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
    if name == "path":
        return from_edges(n, {(i, i + 1): float(rng.uniform(1, 5)) for i in range(n - 1)})
    if name == "path_equal":
        return from_edges(n, {(i, i + 1): 1.0 for i in range(n - 1)})
    if name == "star":
        return from_edges(n, {(0, i): float(rng.uniform(1, 5)) for i in range(1, n)})
    if name == "star_equal":
        return from_edges(n, {(0, i): 1.0 for i in range(1, n)})
    if name == "complete":
        return from_edges(n, {p: float(rng.uniform(1, 5)) for p in pairs})
    if name == "complete_equal":
        return from_edges(n, dict.fromkeys(pairs, 1.0))
    if name == "geometric_equal":
        return from_edges(n, dict.fromkeys(_edges(geometric(n, rng)), 1.0))
    assert name == "disconnected"
    parts = [geometric(max(1, n // 3), rng), geometric(1, rng), geometric(n // 2, rng)]
    return _disjoint_union(parts)


def _edges(adj: Adj) -> list[tuple[int, int]]:
    return [(i, j) for i in adj for j in adj[i] if i < j]


def _disjoint_union(parts: list[Adj]) -> Adj:
    dist, offset = {}, 0
    for part in parts:
        for i, j in _edges(part):
            dist[(i + offset, j + offset)] = part[i][j][0]
        offset += len(part)
    return from_edges(offset, dist)


FAMILIES = ["path", "path_equal", "star", "star_equal", "complete", "complete_equal",
            "geometric_equal", "disconnected"]


@pytest.mark.parametrize("name", FAMILIES)
@pytest.mark.parametrize("n", [1, 2, 3, 7, 30, 64])
def test_structured_graphs_give_networkx_mst(name, n):
    for seed in range(4):
        adj = family(name, n, np.random.default_rng(seed))
        check_all_schedules(adj, f"family({name!r}, {n}, default_rng({seed}))", seed=100 * seed)


def test_many_components_and_isolated_nodes():
    rng = np.random.default_rng(5)
    adj = _disjoint_union([geometric(k, rng) for k in [1, 5, 1, 1, 12, 2, 40, 1]])
    assert nx.number_connected_components(to_nx(adj)) >= 8
    check_all_schedules(adj, "many components", seed=5)


# -- exact small cases -----------------------------------------------------------------------

def test_isolated_node_halts_on_start_without_messages():
    node = GhsNode(3, 0, {})
    assert node.start() == []
    assert node.halted and node.tree_neighbours == [] and node.sent == Counter()


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("schedule", range(3))
def test_two_nodes_exchange_exactly_six_messages(seed, schedule):
    adj = from_edges(2, {(0, 1): 2.5})
    nodes, trace = run_case(adj, seed, schedule)
    assert trace.sent_by_type == {"Connect": 2, "Initiate": 2, "Report": 2}
    assert nodes[0].tree_neighbours == [1] and nodes[1].tree_neighbours == [0]
    assert nodes[0].level == nodes[1].level == 1
    assert nodes[0].fragment == nodes[1].fragment == (2.5, 0, 1)
    # Connect -> Initiate -> Report, after the first Connect if one end woke on it
    if SCHEDULES[schedule][0] == "one":
        assert trace.longest_chain == 4
    else:
        assert trace.longest_chain in (3, 4)


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("schedule", range(3))
def test_two_nodes_told_the_count_halt_on_their_crossing_connects(seed, schedule):
    adj = from_edges(2, {(0, 1): 2.5})
    nodes, trace = run_case(adj, seed, schedule, total=True)
    # each Connect says "a fragment of 1"; 1 + 1 = 2 nodes: the merge is the whole tree
    assert trace.sent_by_type == {"Connect": 2}
    assert nodes[0].tree_neighbours == [1] and nodes[1].tree_neighbours == [0]
    assert nodes[0].early and nodes[1].early


def test_a_count_larger_than_the_graph_never_halts_early():
    adj = from_edges(3, {(0, 1): 1.0, (1, 2): 2.0})
    nodes = {i: Watched(i, 0, adj[i], total=4) for i in adj}  # one node too many: no early halt
    trace = run(nodes, 7, sorted(adj))
    check_run(adj, nodes, trace, "total=4")
    assert not any(nd.early for nd in nodes.values()) and trace.sent_by_type["Initiate"] > 0


def test_sleeping_node_wakes_on_its_first_message():
    w = (1.0, 0, 1)
    node = GhsNode(1, 0, {0: w, 2: (3.0, 1, 2)})
    out = node.handle(0, ghs.Connect(0, 0))
    # wake-up: Connect on the lightest edge, which is also the sender's: merge at level 1
    assert out == [Outgoing(0, ghs.Connect(0, 0, 1)),
                   Outgoing(0, ghs.Initiate(0, 1, w, State.FIND))]
    assert node.state is State.FOUND and node.received == {"Connect": 1}


# -- the three waits of the paper ----------------------------------------------------------

def awake(node_id: int, neighbours: dict[int, ghs.Weight]) -> GhsNode:
    node = GhsNode(node_id, 0, neighbours)
    node.start()
    return node


def test_connect_on_basic_edge_from_same_level_waits_for_a_higher_level():
    a, b = (1.0, 0, 1), (2.0, 0, 2)
    node = awake(0, {1: a, 2: b})  # Connect(0) went to 1
    assert node.handle(2, ghs.Connect(0, 0)) == []  # level 0 on a basic edge: wait
    assert node.deferrals == {"Connect": 1} and len(node.deferred) == 1
    out = node.handle(1, ghs.Initiate(0, 1, a, State.FOUND))  # now level 1: absorb node 2
    assert out == [Outgoing(2, ghs.Initiate(0, 1, a, State.FOUND))]
    assert node.deferred == [] and node.tree_neighbours == [1, 2]


def test_test_from_higher_level_waits_until_our_level_catches_up():
    a, b, f = (1.0, 0, 1), (2.0, 0, 2), (0.5, 2, 3)
    node = awake(0, {1: a, 2: b})
    assert node.handle(2, ghs.Test(0, 1, f)) == []
    assert node.deferrals == {"Test": 1}
    out = node.handle(1, ghs.Initiate(0, 1, a, State.FOUND))  # level 1, another fragment
    assert out == [Outgoing(2, ghs.Accept(0))] and node.deferred == []


def test_report_at_core_waits_while_finding():
    a, b = (1.0, 0, 1), (2.0, 0, 2)
    node = awake(0, {1: a, 2: b})
    node.handle(1, ghs.Initiate(0, 1, a, State.FIND))  # core edge 0-1; tests edge 0-2
    assert node.state is State.FIND and node.test_edge == 2
    assert node.handle(1, ghs.Report(0, None)) == []  # the other core reports: wait
    assert node.deferrals == {"Report": 1}
    out = node.handle(2, ghs.Accept(0))  # our best is 0-2; report it, then the waiting one
    # its Report counts itself; its Connect, both sides of the core (1 + the other's 0)
    assert out == [Outgoing(1, ghs.Report(0, b, 1)), Outgoing(2, ghs.Connect(0, 1, 1))]
    assert node.deferred == []


# -- step tagging, bad input ----------------------------------------------------------------

ALL_KINDS = [ghs.Connect(4, 0), ghs.Initiate(4, 1, (1.0, 0, 1), State.FIND),
             ghs.Test(4, 1, (1.0, 0, 1)), ghs.Accept(4), ghs.Reject(4), ghs.Report(4, None),
             ghs.ChangeRoot(4), ghs.Halt(4)]


def test_messages_of_another_step_are_ignored_and_counted():
    node = GhsNode(0, 5, {1: (1.0, 0, 1)})
    for msg in ALL_KINDS:
        assert node.handle(1, msg) == []
    assert node.stale == 8 and node.state is State.SLEEPING
    assert node.received == Counter() and node.deferred == []


@pytest.mark.parametrize("seed", range(3))
def test_stale_messages_do_not_disturb_a_run(seed):
    adj = geometric(25, np.random.default_rng(seed))
    nodes = {i: Watched(i, 5, adj[i]) for i in adj}
    for i, node in nodes.items():
        for j in adj[i]:
            for msg in ALL_KINDS:
                node.handle(j, msg)
    trace = run(nodes, seed)
    check_run(adj, nodes, trace, f"stale, seed={seed}")
    assert all(nd.stale == 8 * len(adj[i]) for i, nd in nodes.items())


def test_message_from_a_stranger_is_dropped_and_counted():
    node = GhsNode(0, 0, {1: (1.0, 0, 1)})
    assert node.handle(7, ghs.Connect(0, 0)) == []
    assert node.dropped == 1 and node.state is State.SLEEPING


def test_not_a_message_is_a_type_error():
    with pytest.raises(TypeError, match="not a GHS message"):
        GhsNode(0, 0, {}).handle(1, ("Connect", 0))


@pytest.mark.parametrize("neighbours, match", [
    ({1: (1.0, 1, 2)}, "must name \\(0, 1\\)"),
    ({0: (1.0, 0, 0)}, "min id < max id"),
    ({1: (math.nan, 0, 1)}, "finite"),
    ({1: (-1.0, 0, 1)}, "finite number >= 0"),
    ({1: (1.0, 0)}, "expected a weight"),
])
def test_bad_neighbour_weights_are_rejected(neighbours, match):
    with pytest.raises(ValueError, match=match):
        GhsNode(0, 0, neighbours)


# -- wire format ----------------------------------------------------------------------------

weights = st.builds(lambda d, a, k: (d, a, a + k), st.floats(0, 1e6), st.integers(0, 2**31),
                    st.integers(1, 2**31))
nats = st.integers(0, 2**62)
messages = st.one_of(
    st.builds(ghs.Connect, nats, nats, nats),
    st.builds(ghs.Initiate, nats, nats, weights, st.sampled_from([State.FIND, State.FOUND])),
    st.builds(ghs.Test, nats, nats, weights),
    *(st.builds(cls, nats) for cls in [ghs.Accept, ghs.Reject, ghs.Halt]),
    st.builds(ghs.ChangeRoot, nats, nats),
    st.builds(ghs.Report, nats, st.none() | weights, nats),
)


def _plain(obj) -> bool:
    if isinstance(obj, list):
        return all(map(_plain, obj))
    return obj is None or type(obj) in (int, float)


@given(messages)
def test_encode_decode_round_trip(msg):
    wire = encode(msg)
    assert _plain(wire)
    assert decode(wire) == msg
    assert decode(msgpack.unpackb(msgpack.packb(wire))) == msg
    assert decode(tuple(wire)) == msg


@pytest.mark.parametrize("obj, match", [
    ("Connect", "non-empty list"), ([], "non-empty list"), (None, "non-empty list"),
    ([99, 0, 0], "unknown kind 99"), ([-1, 0], "unknown kind"), ([True, 0, 0], "unknown kind"),
    (["0", 0, 0], "unknown kind"), ([0, 0, 0], "Connect: expected 4 items"),
    ([3, 0, 0], "Accept: expected 2 items"), ([0, -1, 0, 1], "Connect.step"),
    ([0, 0, 1.0, 1], "Connect.level"), ([0, 0, True, 1], "Connect.level"),
    ([0, 0, 0, -1], "Connect.size"), ([5, 0, None, 1.5], "Report.size"),
    ([6, 0, True], "ChangeRoot.size"), ([6, 0], "ChangeRoot: expected 3 items"),
    ([1, 0, 1, [1.0, 0], 1], "Initiate.fragment"), ([1, 0, 1, "w", 1], "Initiate.fragment"),
    ([1, 0, 1, [math.nan, 0, 1], 1], "finite"), ([1, 0, 1, [math.inf, 0, 1], 1], "finite"),
    ([1, 0, 1, [-0.5, 0, 1], 1], ">= 0"), ([1, 0, 1, [True, 0, 1], 1], "finite"),
    ([1, 0, 1, [1.0, 1, 1], 1], "min id < max id"), ([1, 0, 1, [1.0, 2, 1], 1], "min id"),
    ([1, 0, 1, [1.0, -1, 1], 1], "non-negative int"), ([1, 0, 1, [1.0, 0, 1.5], 1], "int"),
    ([1, 0, 1, [1.0, 0, 1], 0], "Initiate.state"), ([1, 0, 1, [1.0, 0, 1], 3], "state"),
    ([1, 0, 1, [1.0, 0, 1], 1.0], "state"), ([1, 0, 1, [1.0, 0, 1], True], "state"),
    ([2, 0, 1, None], "Test.fragment"), ([5, 0, "inf", 1], "Report.best"),
    ([5, 0, [1.0, 0, 1, 2], 1], "Report.best"), ([7, 0, 0], "Halt: expected 2 items"),
])
def test_decode_rejects_malformed_input(obj, match):
    with pytest.raises(ValueError, match=match):
        decode(obj)


# -- properties over graphs and schedules -------------------------------------------------

@st.composite
def graphs(draw) -> Adj:
    n = draw(st.integers(1, 18))
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
    density = draw(st.floats(0.0, 1.0))
    dists = st.sampled_from([1.0, 2.0, 3.0]) | st.floats(0.0, 10.0)
    return from_edges(n, {p: draw(dists) for p in pairs if draw(st.floats(0, 1)) < density})


@settings(max_examples=300, deadline=None)
@given(graphs(), st.integers(0, 2**32), st.integers(0, 2), st.booleans())
def test_property_any_graph_any_schedule(adj, seed, schedule, total):
    nodes, trace = run_case(adj, seed, schedule, total=total)
    check_run(adj, nodes, trace, f"seed={seed} schedule={schedule} total={total} adj={adj}")


@settings(max_examples=50, deadline=None)
@given(graphs(), st.integers(0, 2**32), st.integers(0, 2))
def test_property_a_seed_replays_its_run(adj, seed, schedule):
    (n1, t1), (n2, t2) = run_case(adj, seed, schedule), run_case(adj, seed, schedule)
    assert t1 == t2
    assert [nd.tree_neighbours for nd in n1.values()] == [nd.tree_neighbours for nd in n2.values()]


# -- purity of the core -----------------------------------------------------------------------

@pytest.mark.parametrize("module", [ghs, ghs_messages, ghs_rng, asyncnet],
                         ids=["ghs", "ghs_messages", "ghs_rng", "asyncnet"])
def test_core_modules_do_no_io(module):
    tree = ast.parse(Path(module.__file__).read_text())
    imported = {a.name.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.Import)
                for a in n.names}
    imported |= {n.module.split(".")[0] for n in ast.walk(tree)
                 if isinstance(n, ast.ImportFrom) and n.module}
    assert not imported & {"zenoh", "rerun", "time", "socket", "threading"}
    assert not any(isinstance(n, ast.Name) and n.id == "print" for n in ast.walk(tree))
