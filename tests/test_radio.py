"""The radio medium (common.protocol.medium): beacons go only to the agents within range.

The supervisor tells each agent, with its StepStart, which agents the medium links it with (a
superset of those within r by believed positions); the agent beacons only them, waits only for
them, and still drops any beacon from beyond r.  The beacons sent must be exactly the pairs
within r, and the run must still equal the centralised one.
"""

from __future__ import annotations

import math
import random

from covtrack.common.control.lloyd import Params, believed_position
from covtrack.common.protocol import messages as m
from covtrack.common.protocol.agent import AgentProtocol
from covtrack.common.protocol.link import round_of
from covtrack.common.protocol.medium import in_range, pairs_within
from covtrack.common.scenario.schema import from_dict
from covtrack.common.types import SUPERVISOR
from tests.support.system import System, assert_same_run, beacon_pairs, central

SIXTEEN = {"run": {"name": "sixteen", "steps": 12},  # the scenario of tests/test_distributed.py
           "agents": {"count": 16, "layout_spacing_m": 3.0, "layout_origin": [-14.0, -4.0]},
           "targets": {"formation": {"kind": "grid", "rows": 3, "cols": 4, "spacing_m": 2.0},
                       "motion": {"kind": "linear", "velocity_m_per_step": [0.3, 0.0]}}}


def params(n: int = 3, r: float = 6.0, noise: float = 0.0) -> Params:
    raw = {"agents": {"count": n, "comm_radius_m": r, "noise_std_m": noise}}
    return Params.from_scenario(from_dict(raw))


def brute_force(positions: dict, par: Params, step: int) -> dict[int, tuple[int, ...]]:
    b = {i: believed_position(p, par, step, i) for i, p in positions.items()}
    return {i: tuple(j for j in sorted(b) if j != i and math.hypot(b[j][0] - b[i][0],
                                                                   b[j][1] - b[i][1])
                     <= par.comm_radius) for i in b}


def test_in_range_equals_the_brute_force_pairs_within_r_by_believed_positions():
    rng = random.Random(3)
    par = params(80, 6.0, noise=0.4)
    pos = {i: (rng.uniform(0, 40), rng.uniform(0, 40)) for i in range(80)}
    for step in (0, 5):
        got = in_range(pos, par, step)
        assert got == brute_force(pos, par, step)
        assert all(i not in js and all(i in got[j] for j in js) for i, js in got.items())
    # the noise moved the links: step 0 by true positions would give other pairs
    assert in_range(pos, params(80, 6.0), 0) != in_range(pos, par, 0)


def test_pairs_exactly_at_r_are_linked_and_lone_agents_have_nobody():
    par = params(4, 6.0)
    got = in_range({0: (0.0, 0.0), 1: (6.0, 0.0), 2: (12.0, 0.0), 3: (30.0, 0.0)}, par, 0)
    assert got == {0: (1,), 1: (0, 2), 2: (1,), 3: ()}
    assert in_range({7: (1.0, 1.0)}, par, 0) == {7: ()}
    assert pairs_within({0: (0.0, 0.0), 1: (0.0, 2.0), 2: (2.5, 0.0)}, 2.0) == {(0, 1)}


def started(in_range_ids, agent_pos=(0.0, 0.0)) -> tuple[AgentProtocol, list]:
    raw = {"run": {"steps": 1}, "agents": {"positions": [[0.0, 0.0], [5.0, 0.0], [10.0, 0.0]],
                                           "sensing_radius_m": 2.5, "comm_radius_m": 6.0}}
    a = AgentProtocol(0, agent_pos, Params.from_scenario(from_dict(raw)))
    return a, a.handle(round_of(0, 0), m.StepStart(0, (), (0, 1, 2), (), in_range_ids))


def test_a_wrong_superset_from_the_medium_still_drops_the_beacon_beyond_r():
    """The medium wrongly links agent 0 with agent 2 (10 m > r = 6 m): agent 0 beacons it and
    waits for it, but counts its beacon as beyond the radio and does not use it."""
    a, out = started((1, 2))
    assert [s.dst for s in out] == [("agent", 1), ("agent", 2)]
    assert a.handle(round_of(0, 0), m.AgentPos(0, 1, (4.0, 0.0))) == []  # still waits for 2
    assert a.node is None and "beacons missing [2]" in a.status()
    out = a.handle(round_of(0, 0), m.AgentPos(0, 2, (10.0, 0.0)))
    assert a.counters["beyond_radio"] == 1
    assert list(a.sensed.heard) == [1] and list(a.sensed.coverage.voronoi) == [1]
    # GHS with 1 only: its one link is its tree link at once, so Done goes out with it
    assert {(s.dst, s.msg.KIND) for s in out} == {(("agent", 1), "Ghs"), (SUPERVISOR, "Done")}
    assert a.node.settled and not a.node.halted and a.node.tree_neighbours == [1]


def test_a_beacon_from_outside_the_medium_links_is_dropped():
    a, out = started((1,))
    assert [s.dst for s in out] == [("agent", 1)]
    a.handle(round_of(0, 0), m.AgentPos(0, 2, (4.0, 0.0)))  # within r, but not linked
    assert a.counters["not_in_range"] == 1 and a.node is None
    a.handle(round_of(0, 0), m.AgentPos(0, 1, (5.0, 0.0)))
    assert list(a.sensed.heard) == [1] and a.counters["beyond_radio"] == 0


def test_in_memory_sixteen_agents_beacon_exactly_the_pairs_within_r():
    """N = 16 with localisation noise: AgentPos frames per step = the ordered pairs within r by
    believed positions (brute force), fewer than N (N - 1), and the run equals the centralised
    one."""
    raw = {**SIXTEEN, "agents": {**SIXTEEN["agents"], "noise_std_m": 0.05}}
    sc = from_dict(raw)
    system = System(sc, 4)
    ref = central(sc)
    assert_same_run(system.run(), ref)
    par = Params.from_scenario(sc)
    want = [beacon_pairs(rec, par) for rec in ref]
    got = [system.sent[("AgentPos", k)] for k in range(sc.run.steps)]
    assert got == want
    assert got[0] == 102 and max(got) < 16 * 15  # the grid of spacing 3 m, r = 6 m, at first
