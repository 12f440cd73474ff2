"""The link layer (common.protocol.link) in memory: injected faults, and ARQ delivering exactly
once, in order, whatever is lost, duplicated or reordered — with a simulated clock, no sockets."""

from __future__ import annotations

import dataclasses

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from covtrack.common.protocol.faults import FAULT_FIELDS
from covtrack.common.protocol.link import (
    Endpoint,
    FaultModel,
    Injector,
    LinkFaults,
    model_from_spec,
    parse_addr,
    parse_kill,
    round_of,
)
from covtrack.common.protocol.messages import Ack, Frame
from covtrack.common.scenario.schema import (
    FaultOverride,
    FaultSpec,
    LinkFaultSpec,
    NodeFaults,
    load,
)

A, B = ("agent", 0), ("agent", 1)


def simulate(faults: LinkFaults, seed: int, n: int, rnd: int = 5, horizon: float = 60.0):
    """A sends n payloads to B over a faulty link (both directions); returns what B delivered
    and the endpoints."""
    model = FaultModel(default=faults, seed=seed)
    ea, eb = Endpoint(A, rto_s=0.03, max_rto_s=0.3), Endpoint(B, rto_s=0.03, max_rto_s=0.3)
    ia, ib = Injector(A, model), Injector(B, model)
    now, got = 0.0, []
    for i in range(n):
        ib.arrive(ea.send(rnd, B, f"m{i}".encode(), now), now)
    while now < horizon and (ea.pending() or ib.next_time() is not None):
        for fr in ib.due(now):
            got += [p.decode() for _, _, p in eb.receive(fr, now)]
        for fr in ia.due(now):
            ea.receive(fr, now)
        for fr in eb.poll(now):
            ia.arrive(fr, now)
        for fr in ea.poll(now):
            ib.arrive(fr, now)
        now += 0.001
    return got, ea, eb, ib


@settings(max_examples=60, deadline=None)
@given(loss=st.floats(0, 0.5), dup=st.floats(0, 0.3), reorder=st.floats(0, 0.3),
       latency=st.floats(0, 10), jitter=st.floats(0, 10), seed=st.integers(0, 10**6),
       n=st.integers(1, 40))
def test_arq_delivers_every_payload_once_in_order(loss, dup, reorder, latency, jitter, seed, n):
    faults = LinkFaults(loss, latency, jitter, dup, reorder)
    got, ea, _, _ = simulate(faults, seed, n)
    assert got == [f"m{i}" for i in range(n)], f"seed {seed}"
    assert ea.pending() == 0


def test_faults_are_injected_at_the_configured_rate():
    got, ea, eb, ib = simulate(LinkFaults(loss=0.3), seed=1, n=400)
    assert len(got) == 400
    lost = ib.counters["fault.lost"]  # frames A -> B lost, retransmissions included
    arrived = ea.counters["link.data_sent"] + ea.counters["link.retransmits"]
    assert 0.25 < lost / arrived < 0.35
    assert ea.counters["link.retransmits"] >= lost


def test_no_fault_means_no_acks_and_no_retransmissions():
    model = FaultModel()
    assert model.none
    ea, eb = Endpoint(A, arq=False), Endpoint(B, arq=False)
    frames = [ea.send(1, B, b"x%d" % i, 0.0) for i in range(5)]
    out = [p for fr in frames for _, _, p in eb.receive(fr, 0.0)]
    assert out == [b"x0", b"x1", b"x2", b"x3", b"x4"]
    assert eb.poll(10.0) == [] and ea.poll(10.0) == [] and ea.pending() == 0
    assert eb.receive(frames[2], 0.0) == []  # a duplicate is still dropped
    assert eb.counters["link.duplicates"] == 1


def test_older_rounds_are_dropped_and_forgotten():
    ea, eb = Endpoint(A), Endpoint(B)
    old = ea.send(round_of(3, 0), B, b"old", 0.0)
    ea.advance(round_of(4, 0))
    eb.advance(round_of(4, 0))
    assert ea.pending() == 0  # the old stream is gone
    assert eb.receive(old, 0.0) == []
    assert eb.counters["link.stale_round"] == 1
    new = ea.send(round_of(4, 1), B, b"new", 0.0)
    assert [p for _, _, p in eb.receive(new, 0.0)] == [b"new"]


def test_a_restarted_peer_gets_fresh_streams():
    ea = Endpoint(A)
    for i in range(3):
        ea.send(7, B, b"%d" % i, 0.0)
    ea.forget_peer(B)
    fresh = Endpoint(B)  # the new process
    fr = ea.send(7, B, b"again", 0.0)
    assert fr.seq == 0
    assert [p for _, _, p in fresh.receive(fr, 0.0)] == [b"again"]


def test_misrouted_frames_are_counted():
    eb = Endpoint(B)
    fr = Frame(1, "agent", 0, "agent", 5, 0, b"x")
    assert eb.receive(fr, 0.0) == []
    assert eb.counters["link.misrouted"] == 1
    ack = Ack(1, "agent", 0, "agent", 1, 3, ())
    assert eb.receive(ack, 0.0) == []


def test_fault_model_precedence_link_over_node_over_default():
    sc = load("scenarios/base.toml", [
        "faults.loss=0.1",
        'faults.nodes=[{node = "agent:3", loss = 0.3, latency_ms = 4.0}]',
        'faults.links=[{src = "agent:3", dst = "agent:1", loss = 0.5}]'])
    m = model_from_spec(sc.faults)
    assert m.for_link(("agent", 0), ("agent", 1)).loss == 0.1
    assert m.for_link(("agent", 1), ("agent", 3)) == LinkFaults(0.3, 4.0, 0.0, 0.0, 0.0)
    assert m.for_link(("agent", 3), ("agent", 1)).loss == 0.5
    assert m.for_link(("agent", 3), ("agent", 1)).latency_ms == 0.0  # link table wins whole


def test_every_fault_dataclass_has_the_fault_fields_in_order():
    names = ["loss", "latency_ms", "jitter_ms", "duplicate", "reorder"]
    assert [f.name for f in FAULT_FIELDS] == names
    assert [f.name for f in dataclasses.fields(LinkFaults)] == names
    assert [f.name for f in dataclasses.fields(FaultSpec)][:5] == names
    assert [f.name for f in dataclasses.fields(FaultOverride)] == names
    assert [f.name for f in dataclasses.fields(NodeFaults)] == [*names, "node"]
    assert [f.name for f in dataclasses.fields(LinkFaultSpec)] == [*names, "src", "dst"]
    assert LinkFaults() == LinkFaults(0.0, 0.0, 0.0, 0.0, 0.0) and LinkFaults().none
    assert not LinkFaults(reorder=0.1).none and not FaultModel(LinkFaults(jitter_ms=1.0)).none
    assert NodeFaults(node="agent:1").loss is None and FaultSpec().latency_ms == 0.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        LinkFaults().loss = 0.5


def test_the_same_seed_draws_the_same_faults():
    a = simulate(LinkFaults(loss=0.2, jitter_ms=5), seed=9, n=50)[3].counters
    b = simulate(LinkFaults(loss=0.2, jitter_ms=5), seed=9, n=50)[3].counters
    c = simulate(LinkFaults(loss=0.2, jitter_ms=5), seed=10, n=50)[3].counters
    assert a == b and a != c


@pytest.mark.parametrize("text", ["agent", "agent:x", "robot:1", "agent:-1", ""])
def test_bad_addresses_are_rejected(text):
    with pytest.raises(ValueError, match="kind:id"):
        parse_addr(text)


def test_kill_schedule_parses():
    assert parse_kill("agent:3@step:10") == (("agent", 3), 10)
    with pytest.raises(ValueError, match="agent:3@step:10"):
        parse_kill("agent:3@10")
