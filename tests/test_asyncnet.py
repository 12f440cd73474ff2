"""Tests for tests.support.asyncnet: FIFO links, seeded replay, causal depth, guards."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from tests.support.asyncnet import AsyncNetwork, run


@dataclass(frozen=True)
class Out:
    dst: int
    msg: object


@dataclass(frozen=True)
class Num:
    k: int


class Burst:
    """Node 0 sends 0..count-1 to every other node on start; the others record arrivals."""

    def __init__(self, me: int, others: list[int], count: int) -> None:
        self.me, self.others, self.count = me, others, count
        self.got: dict[int, list[int]] = {}
        self.started = 0

    def start(self) -> list[Out]:
        self.started += 1
        if self.me != 0:
            return []
        return [Out(j, Num(k)) for k in range(self.count) for j in self.others]

    def handle(self, src: int, msg: Num) -> list[Out]:
        self.got.setdefault(src, []).append(msg.k)
        return []


class Relay:
    """A ring: each node forwards Num(k) to the next one until k reaches `hops`."""

    def __init__(self, me: int, n: int, hops: int) -> None:
        self.me, self.n, self.hops = me, n, hops

    def start(self) -> list[Out]:
        return [Out((self.me + 1) % self.n, Num(1))] if self.me == 0 else []

    def handle(self, src: int, msg: Num) -> list[Out]:
        if msg.k >= self.hops:
            return []
        return [Out((self.me + 1) % self.n, Num(msg.k + 1))]


class Join:
    """A sends to B and C; C forwards to B; B answers A after hearing both (chain 1, 2, 3)."""

    def __init__(self, me: str) -> None:
        self.me, self.heard = me, 0

    def start(self) -> list[Out]:
        return [Out("B", Num(0)), Out("C", Num(0))] if self.me == "A" else []

    def handle(self, src: str, msg: Num) -> list[Out]:
        if self.me == "C":
            return [Out("B", Num(1))]
        if self.me == "B":
            self.heard += 1
            return [Out("A", Num(2))] if self.heard == 2 else []
        return []


def burst_nodes(count: int = 40) -> dict[int, Burst]:
    ids = list(range(5))
    return {i: Burst(i, [j for j in ids if j != i], count) for i in ids}


@pytest.mark.parametrize("seed", range(20))
def test_links_are_fifo(seed):
    nodes = burst_nodes()
    trace = run(nodes, seed, link_sigma=2.0)
    for j in range(1, 5):
        assert nodes[j].got[0] == list(range(40)), f"seed={seed}"
    assert trace.messages == 4 * 40
    assert len(trace.deliveries) == 160


def test_interleavings_depend_on_the_seed_and_replay_exactly():
    orders = set()
    for seed in range(10):
        first = run(burst_nodes(), seed)
        again = run(burst_nodes(), seed)
        assert first == again, f"seed={seed} did not replay"
        orders.add(tuple((s, d, m.k) for s, d, m in first.deliveries))
    assert len(orders) == 10


def test_events_are_in_time_order_and_record_wakeups():
    nodes = burst_nodes(3)
    trace = run(nodes, 7, wake=[0, 3])
    times = [e.time for e in trace.events]
    assert times == sorted(times)
    assert sorted(e.dst for e in trace.events if e.src is None) == [0, 3]
    assert [nodes[i].started for i in range(5)] == [1, 0, 0, 1, 0]


@pytest.mark.parametrize("seed", range(5))
def test_longest_chain_counts_hops(seed):
    nodes = {i: Relay(i, 4, hops=9) for i in range(4)}
    trace = run(nodes, seed)
    assert trace.messages == 9
    assert trace.longest_chain == 9
    assert [e.depth for e in trace.events if e.src is not None] == list(range(1, 10))


@pytest.mark.parametrize("seed", range(10))
def test_longest_chain_is_causal_whatever_the_order(seed):
    trace = run({k: Join(k) for k in "ABC"}, seed)
    assert trace.messages == 4
    assert trace.longest_chain == 3


def test_no_messages_no_chain():
    trace = run({0: Burst(0, [], 5)}, 0)
    assert trace.messages == 0 and trace.longest_chain == 0
    assert len(trace.events) == 1


def test_runaway_protocol_is_stopped_with_its_seed():
    nodes = {i: Relay(i, 2, hops=10**9) for i in range(2)}
    net = AsyncNetwork(nodes, 42)
    net.wake([0])
    with pytest.raises(RuntimeError, match="seed=42"):
        net.run(max_events=100)


def test_unknown_destination_is_an_error():
    nodes = {0: Burst(0, [9], 1)}
    with pytest.raises(ValueError, match="unknown node 9"):
        run(nodes, 3)
