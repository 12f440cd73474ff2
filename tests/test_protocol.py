"""The agent step protocol (common.protocol.agent), driven in memory under random message orders.

A small seeded scheduler plays the supervisor and the network: messages on one directed link stay
FIFO (as on a Zenoh session), links interleave at random.  Every schedule must reproduce the
centralised simulator exactly, which is what the Zenoh runtime relies on.
"""

from __future__ import annotations

import random
from collections import deque

import pytest

from covtrack.common.centralized import initial_state, simulate_step, step_rect, target_positions
from covtrack.common.control import trajectories as tj
from covtrack.common.control.lloyd import Params
from covtrack.common.protocol import messages as m
from covtrack.common.protocol.agent import AgentProtocol
from covtrack.common.protocol.link import round_of
from covtrack.common.scenario.schema import from_dict, load


class Net:
    """FIFO per (src, dst) link; the next link to deliver is drawn from a seeded RNG."""

    def __init__(self, seed: int):
        self.rng = random.Random(seed)
        self.links: dict[tuple, deque] = {}

    def send(self, src, dst, msg) -> None:
        self.links.setdefault((src, dst), deque()).append(msg)

    def pop(self):
        live = [k for k, q in self.links.items() if q]
        if not live:
            return None
        key = self.rng.choice(sorted(live, key=repr))
        return key[1], self.links[key].popleft()


def run_step(agents: dict[int, AgentProtocol], net: Net, k: int, sc, params, positions, rnd=None):
    rnd = round_of(k, 0) if rnd is None else rnd
    targets = target_positions(sc, k)
    rect, boundary = step_rect(params, positions, targets)
    live = tuple(sorted(agents))
    tids = tuple(range(len(targets)))
    for i in agents:
        net.send("sup", i, (rnd, m.StepStart(k, tuple(boundary), live, tids)))
        for t, o in enumerate(targets):
            net.send(("t", t), i, (rnd, m.TargetPos(k, t, o)))
    for i in boundary:
        net.send("sup", i, (rnd, m.Rect(k, rect)))
    done = {}
    while (item := net.pop()) is not None:
        dst, (r, msg) = item
        for s in agents[dst].handle(r, msg):
            if s.dst[0] == "agent":
                net.send(dst, s.dst[1], (r, s.msg))
            else:
                assert s.dst == ("supervisor", 0) and isinstance(s.msg, m.Done)
                done[s.msg.agent_id] = s.msg
    return done, targets, rect


def fleet(sc):
    """(params, initial positions, one AgentProtocol per agent) of a scenario."""
    params = Params.from_scenario(sc)
    positions = {i: tuple(p) for i, p in enumerate(sc.agents.positions)}
    return params, positions, {i: AgentProtocol(i, p, params) for i, p in positions.items()}


def run_protocol(sc, seed: int, steps: int):
    params, positions, agents = fleet(sc)
    net = Net(seed)
    out = []
    for k in range(steps):
        done, _, _ = run_step(agents, net, k, sc, params, positions)
        assert sorted(done) == sorted(agents), f"seed {seed} step {k}: missing Done"
        positions = {i: d.goal for i, d in done.items()}
        out.append(done)
    return out


def central(sc, steps: int):
    params = Params.from_scenario(sc)
    st = initial_state(sc)
    recs = []
    for _ in range(steps):
        rec, st = simulate_step(sc, params, st)
        recs.append(rec)
    return recs


def assert_same(done_steps, records):
    for done, rec in zip(done_steps, records, strict=True):
        for a in rec["agents"]:
            d = done[a["id"]]
            assert list(d.pos) == a["pos"] and list(d.goal) == a["goal"]
            assert list(d.centroid) == a["centroid"]
            assert list(d.voronoi) == a["voronoi"] and list(d.mst) == a["mst"]
            assert d.boundary == a["boundary"]


@pytest.mark.parametrize("seed", range(6))
def test_base_scenario_any_message_order_equals_centralised(seed):
    sc = load("scenarios/base.toml")
    assert_same(run_protocol(sc, seed, 12), central(sc, 12))


@pytest.mark.parametrize("seed", range(3))
def test_importance_method_equals_centralised(seed):
    raw = {"run": {"steps": 8}, "agents": {"count": 7, "layout_spacing_m": 2.5},
           "tracking": {"method": "importance", "area": [-5.0, 15.0, -5.0, 15.0]},
           "targets": {"formation": {"kind": "grid", "rows": 2, "cols": 2, "center": [6.0, 5.0]},
                       "motion": {"kind": "linear", "velocity_m_per_step": [0.2, 0.1]}}}
    sc = from_dict(raw)
    assert_same(run_protocol(sc, seed, 8), central(sc, 8))


def test_messages_of_a_later_step_are_held_and_earlier_ones_dropped():
    sc = load("scenarios/base.toml")
    params = Params.from_scenario(sc)
    a = AgentProtocol(0, tuple(sc.agents.positions[0]), params)
    early = m.AgentPos(3, 1, (0.0, 0.0))
    assert a.handle(round_of(3, 0), early) == []
    assert a.counters["held_future"] == 1
    out = a.handle(round_of(0, 0), m.StepStart(0, (), tuple(range(6))))
    assert [s.dst for s in out] == [("agent", j) for j in range(1, 6)]
    assert all(isinstance(s.msg, m.AgentPos) for s in out)
    assert a.handle(round_of(0, 0), m.StepStart(0, (), tuple(range(6)))) == []  # duplicate
    assert a.counters["stale"] == 1


def test_a_redone_step_rewinds_and_ignores_the_aborted_round():
    """Step 0 is aborted half-way (round 0) and redone (round 1): same result as once."""
    sc = load("scenarios/base.toml")
    params, positions, agents = fleet(sc)
    net = Net(3)
    targets = target_positions(sc, 0)
    rect, boundary = step_rect(params, positions, targets)
    for i in agents:  # round 0: only some agents hear the start; a few messages flow
        if i % 2 == 0:
            net.send("sup", i, (round_of(0, 0), m.StepStart(0, tuple(boundary), tuple(agents))))
    for _ in range(7):
        item = net.pop()
        if item is None:
            break
        dst, (r, msg) = item
        for s in agents[dst].handle(r, msg):
            net.send(dst, s.dst[1], (r, s.msg))
    done, _, _ = run_step(agents, net, 0, sc, params, positions, rnd=round_of(0, 1))
    ref = central(sc, 1)[0]
    assert_same([done], [ref])


def test_beacons_from_beyond_r_are_not_used():
    raw = {"run": {"steps": 1}, "agents": {"positions": [[0.0, 0.0], [5.0, 0.0], [10.0, 0.0]],
                                           "sensing_radius_m": 2.5, "comm_radius_m": 6.0}}
    sc = from_dict(raw)
    done = run_protocol(sc, 0, 1)[0]
    assert done[0].counters["beyond_radio"] == 1  # agent 2 is 10 m away
    assert done[1].counters["beyond_radio"] == 0
    assert list(done[0].mst) == [1] and list(done[2].mst) == [1]


def test_trajectories_match_what_targets_publish():
    sc = load("scenarios/base.toml")
    f, mo = sc.targets.formation, sc.targets.motion
    assert target_positions(sc, 7) == [tj.position(f, mo, t, 7) for t in range(sc.n_targets)]


def test_a_step_redone_after_done_rewinds_positions():
    sc = load("scenarios/base.toml")
    params, positions, agents = fleet(sc)
    net = Net(5)
    first, _, _ = run_step(agents, net, 0, sc, params, positions, rnd=round_of(0, 0))
    assert all(a.pos == first[i].goal for i, a in agents.items())  # everyone moved
    again, _, _ = run_step(agents, net, 0, sc, params, positions, rnd=round_of(0, 1))
    assert all(a.counters["redone"] == 1 for a in agents.values())
    assert_same([again], central(sc, 1))
