"""Tests for common.protocol.ghs_rng (GHS on the relative neighbourhood graph) and the batching
of GHS messages (ghs.frames, ghs_messages.encode_frames / decode_frame).

The RNG is checked against a brute-force one computed from the global graph, the trees against
networkx's minimum spanning forest of the full graph, on point sets full of ties (grids,
lattices, integer coordinates) and with the best-effort channel's asymmetric knowledge.
"""

from __future__ import annotations

import dataclasses
import itertools
import random

import msgpack
import networkx as nx
import pytest

from covtrack.common.geometry.mst import disk_graph, edge_weight
from covtrack.common.protocol import ghs
from covtrack.common.protocol import messages as m
from covtrack.common.protocol.channel import Channel, passes
from covtrack.common.protocol.ghs_messages import BATCH_MAX, decode_frame, encode_frames
from covtrack.common.protocol.ghs_rng import linked_by, rng_links
from covtrack.common.scenario.schema import FaultSpec
from tests.test_ghs import ALL_KINDS, COMM_RADIUS_M, check_all_schedules, point_set, to_nx

Pts = dict[int, tuple[float, float]]


def agreed_graph(pts: Pts, channel: Channel | None, step: int = 0) -> dict:
    """G: the pairs within r whose two beacons both arrive (``channel.mutual`` on both sides)."""
    full = disk_graph(pts, COMM_RADIUS_M)

    def both(i: int, j: int) -> bool:
        a, b = ("agent", i), ("agent", j)
        return passes(channel, step, a, b, "AgentPos") and passes(channel, step, b, a, "AgentPos")

    return {i: {j: w for j, w in full[i].items() if both(i, j)} for i in full}


def local_rng(pts: Pts, g: dict, linked) -> dict:
    """What each agent keeps, from its own links and the beacons of its neighbours only."""
    return {i: rng_links(g[i], {j: pts[j] for j in g[i]}, linked) for i in g}


def global_rng(g: dict) -> set[tuple[int, int]]:
    """Brute force over the whole graph: (i, j) is kept unless a common neighbour k of G has
    both links lighter (the witness lies in G: both of its links are)."""
    kept = set()
    for i in g:
        for j, w in g[i].items():
            if i < j and not any(g[i][k] < w and g[j][k] < w for k in g[i].keys() & g[j].keys()):
                kept.add((i, j))
    return kept


def edges(adj: dict) -> set[tuple[int, int]]:
    return {(i, j) for i in adj for j in adj[i] if i < j}


def msf(adj: dict) -> set[tuple[int, int]]:
    return {tuple(sorted(e)) for e in nx.minimum_spanning_tree(to_nx(adj)).edges}


def check_pruning(pts: Pts, g: dict, kept: dict, where: str) -> None:
    assert all((i in kept[j]) for i in kept for j in kept[i]), f"ends disagree: {where}"
    assert all(kept[i][j] == g[i][j] for i in kept for j in kept[i]), where
    assert edges(kept) == global_rng(g), f"not the RNG of G: {where}"
    assert msf(kept) == msf(g), f"the tree changed: {where}"


def lossy(seed: int, loss: float) -> Channel:
    spec = dataclasses.replace(FaultSpec(), delivery="best-effort", loss=loss, seed=seed)
    return Channel.from_spec(spec)


@pytest.mark.parametrize("case", range(120))
def test_rng_holds_the_mst_and_both_ends_decide_alike(case):
    pts = point_set(case)
    g = agreed_graph(pts, None)
    check_pruning(pts, g, local_rng(pts, g, None), f"point_set({case})")


def test_rng_of_the_swarm_block_is_its_grid():
    """A 10 x 10 block 2.5 m apart, r = 6 m: only the 2.5 m links have no lighter witness."""
    pts = {10 * a + b: (2.5 * a, 2.5 * b) for a in range(10) for b in range(10)}
    kept = local_rng(pts, disk_graph(pts, COMM_RADIUS_M), None)
    expected = {(i, j) for i in pts for j in pts if i < j and j - i in (1, 10)
                and abs(pts[i][0] - pts[j][0]) + abs(pts[i][1] - pts[j][1]) == 2.5}
    assert edges(kept) == expected and len(expected) == 180


def test_a_square_of_equal_sides_keeps_its_sides_and_the_ids_break_the_tie():
    pts = {0: (0.0, 0.0), 1: (2.0, 0.0), 2: (2.0, 2.0), 3: (0.0, 2.0)}
    g = disk_graph(pts, COMM_RADIUS_M)
    kept = local_rng(pts, g, None)
    assert edges(kept) == {(0, 1), (1, 2), (2, 3), (0, 3)}  # the diagonals have witnesses
    assert msf(kept) == {(0, 1), (1, 2), (0, 3)}  # (2.0, 2, 3) is the heaviest side


@pytest.mark.parametrize("ids, dropped", [((0, 1, 2), (0, 2)), ((0, 2, 1), (0, 2)),
                                          ((2, 1, 0), (1, 2)), ((1, 0, 2), (1, 2))])
def test_a_witness_at_the_same_distance_counts_only_if_its_ids_are_lighter(ids, dropped):
    """|pq| = |pr| = 5, |qr| = sqrt(20): of the two 5 m links the one with the larger
    (min id, max id) is dropped, the other kept, whichever agent looks."""
    p, q, r = ids
    pts = {p: (0.0, 0.0), q: (5.0, 0.0), r: (3.0, 4.0)}
    kept = local_rng(pts, disk_graph(pts, COMM_RADIUS_M), None)
    assert edges(kept) == {(0, 1), (0, 2), (1, 2)} - {dropped}


@pytest.mark.parametrize("case", range(60))
def test_best_effort_both_ends_decide_alike_with_the_channels_witness(case):
    pts, channel = point_set(case), lossy(case, (0.1, 0.3, 0.6)[case % 3])
    for step in (0, 3):
        g = agreed_graph(pts, channel, step)
        kept = local_rng(pts, g, linked_by(channel, step))
        check_pruning(pts, g, kept, f"point_set({case}), step {step}")


@pytest.mark.parametrize("case", range(0, 60, 3))
def test_best_effort_ghs_over_the_pruned_graph_gives_gs_tree(case):
    pts, channel = point_set(case), lossy(case, 0.3)
    g = agreed_graph(pts, channel)
    check_all_schedules(local_rng(pts, g, linked_by(channel, 0)), f"best effort, case {case}",
                        seed=case, reference=g)


def test_best_effort_without_the_channels_witness_the_ends_disagree():
    """The control: judging a witness by distance alone (as if j had heard it) breaks the
    symmetry GHS needs — so the channel check in ``linked_by`` is doing the work."""
    disagreements = 0
    for case in range(30):
        pts, channel = point_set(case), lossy(case, 0.3)
        g = agreed_graph(pts, channel)
        kept = local_rng(pts, g, None)
        disagreements += sum(i not in kept[j] for i in kept for j in kept[i])
    assert disagreements > 0


def test_linked_by_is_none_for_reliable_delivery_and_symmetric_otherwise():
    assert linked_by(None, 4) is None
    channel = lossy(3, 0.5)
    linked = linked_by(channel, 4)
    pairs = list(itertools.combinations(range(12), 2))
    assert all(linked(j, k) == linked(k, j) for j, k in pairs)
    assert any(linked(j, k) for j, k in pairs) and not all(linked(j, k) for j, k in pairs)


def test_a_witness_beyond_both_links_does_not_prune():
    """k is a link of i lighter than (i, j) but farther from j than i is: (i, j) stays."""
    pts = {0: (0.0, 0.0), 1: (4.0, 0.0), 2: (-3.0, 0.0)}
    links = {j: edge_weight(0, pts[0], j, pts[j]) for j in (1, 2)}
    assert rng_links(links, pts, None) == links


# -- batching ------------------------------------------------------------------------------

def test_frames_put_one_peers_messages_of_one_moment_in_one_envelope_in_order():
    msgs = ALL_KINDS
    outs = [ghs.Outgoing(1, msgs[0]), ghs.Outgoing(2, msgs[1]), ghs.Outgoing(1, msgs[5]),
            ghs.Outgoing(1, msgs[7])]
    frames = ghs.frames(outs)
    assert [j for j, _ in frames] == [1, 2]
    assert decode_frame(frames[0][1]) == [msgs[0], msgs[5], msgs[7]]
    assert frames[1][1] == ghs.encode(msgs[1]) and decode_frame(frames[1][1]) == [msgs[1]]


@pytest.mark.parametrize("n", [1, 2, BATCH_MAX, BATCH_MAX + 1, 3 * BATCH_MAX + 2])
def test_batches_survive_the_envelope_and_msgpack(n):
    rnd = random.Random(n)
    msgs = [rnd.choice(ALL_KINDS) for _ in range(n)]
    bodies = encode_frames(msgs)
    assert len(bodies) == -(-n // BATCH_MAX)
    got = []
    for body in bodies:
        env = m.Ghs(4, 0, 1, tuple(body))  # the envelope's own validation (depth, length)
        got += decode_frame(msgpack.unpackb(msgpack.packb(env.body), use_list=False))
    assert got == msgs


@pytest.mark.parametrize("body, match", [
    ([[0, 0, 0, 1], [99, 0]], "unknown kind 99"), ([[0, 0, 0, 1], 5], "non-empty list"),
    ([[0, 0, 0, 1]] * (BATCH_MAX + 1), "GHS batch: 17 messages"), ([[]], "non-empty list"),
])
def test_a_malformed_batch_is_refused_whole(body, match):
    with pytest.raises(ValueError, match=match):
        decode_frame(body)
