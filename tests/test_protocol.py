"""The whole step protocol in memory: the supervisor's barrier, the agents and the targets.

``tests.support.system`` runs the protocol objects the processes run (``Barrier``,
``AgentProtocol``, ``TargetProtocol``) over the seeded asynchronous network: FIFO links with
arbitrary delays, liveliness notifications, crashes, respawns, deadlines.  Every schedule, with
or without a crash, must reproduce the centralised simulator step by step (positions within
1e-9, same MST and Voronoi sets), which is what the Zenoh runtime relies on.
"""

from __future__ import annotations

import pytest

from covtrack.common.centralized import target_positions
from covtrack.common.control.lloyd import Params
from covtrack.common.protocol import messages as m
from covtrack.common.protocol.agent import AgentProtocol
from covtrack.common.protocol.link import round_of
from covtrack.common.protocol.target import TargetProtocol
from covtrack.common.scenario.schema import from_dict, load
from tests.support.system import Crash, System, assert_same_run, central

BASE = load("scenarios/base.toml", ["run.steps=12"])
IMPORTANCE = from_dict({
    "run": {"steps": 8}, "agents": {"count": 7, "layout_spacing_m": 2.5},
    "tracking": {"method": "importance", "area": [-5.0, 15.0, -5.0, 15.0]},
    "targets": {"formation": {"kind": "grid", "rows": 2, "cols": 2, "center": [6.0, 5.0]},
                "motion": {"kind": "linear", "velocity_m_per_step": [0.2, 0.1]}}})
REFERENCE = {"base": central(BASE), "importance": central(IMPORTANCE)}
SCENARIOS = {"base": BASE, "importance": IMPORTANCE}


def lost(system: System) -> list[str]:
    return [e["process"] for e in system.sup.bar.events.lost]


@pytest.mark.parametrize("sigma", [0.5, 2.0])
@pytest.mark.parametrize("seed", range(4))
def test_base_scenario_any_schedule_equals_centralised(seed, sigma):
    system = System(BASE, seed, link_sigma=sigma)
    assert_same_run(system.run(), REFERENCE["base"])
    assert system.sup.end.error is None and lost(system) == []


@pytest.mark.parametrize("seed", range(3))
def test_importance_scenario_any_schedule_equals_centralised(seed):
    system = System(IMPORTANCE, seed)
    assert_same_run(system.run(), REFERENCE["importance"])
    assert system.sup.bar.events.redone_steps == 0


CRASHES = [  # (scenario, crashes, processes reported lost, redone steps)
    ("base", [Crash(("agent", 3), 4, 3)], ["agent:3"], 1),  # during the beacons
    ("base", [Crash(("agent", 1), 6, 12)], ["agent:1"], 1),  # during GHS (its 8th-18th)
    ("base", [Crash(("target", 2), 5, 1)], ["target:2"], 1),  # asked for o(5) during step 4
    ("base", [Crash(("agent", 2), 3, 2), Crash(("agent", 4), 3, 2)], ["agent:2", "agent:4"], 1),
    ("base", [Crash(("agent", 3), 2, 3), Crash(("agent", 0), 9, 8)], ["agent:3", "agent:0"], 2),
    ("importance", [Crash(("agent", 2), 3, 4), Crash(("target", 3), 5, 1)],
     ["agent:2", "target:3"], 2),
]


@pytest.mark.parametrize("seed", [1, 7])
@pytest.mark.parametrize("case", range(len(CRASHES)))
def test_a_crash_mid_step_is_respawned_and_the_run_equals_centralised(case, seed):
    name, crashes, who, redone = CRASHES[case]
    system = System(SCENARIOS[name], seed, crashes)
    assert_same_run(system.run(), REFERENCE[name])
    assert sorted(lost(system)) == sorted(who)
    assert system.sup.bar.events.redone_steps == redone


def test_a_redone_step_rewinds_the_agents_that_had_finished_it():
    """Agent 2 dies on its 8th message of step 0: agents 0, 1 and 3 had sent Done(0) and
    moved, 4 and 5 had not; the redo of step 0 rewinds all five to where step 0 began."""
    system = System(BASE, 3, [Crash(("agent", 2), 0, 8)])
    assert_same_run(system.run(), REFERENCE["base"])
    agents = {i: p for (kind, i), p in system.procs.items() if kind == "agent"}
    assert [i for i, p in agents.items() if round_of(0, 0) in p.finished] == [0, 1, 3]
    assert [i for i, p in agents.items() if p.proto.counters["redone"]] == [0, 1, 3, 4, 5]
    assert lost(system) == ["agent:2"]


def test_a_hung_agent_times_out_and_the_run_equals_centralised():
    """A silent agent is never reported by liveliness: the deadline finds it (and those
    waiting for it), they are respawned where the step began, the step is redone."""
    system = System(BASE, 5, [Crash(("agent", 2), 7, 5, hang=True)])
    assert_same_run(system.run(), REFERENCE["base"])
    assert "agent:2" in lost(system) and system.sup.bar.events.redone_steps == 1
    respawned = [a.who for a in system.sup.actions if type(a).__name__ == "Respawn"]
    assert ("agent", 2) in respawned


def test_drop_policy_goes_on_with_the_others():
    sc = load("scenarios/base.toml", ["run.steps=6", 'faults.policy="drop"'])
    system = System(sc, 2, [Crash(("agent", 5), 2, 4)])
    records = system.run()
    assert_same_run({k: records[k] for k in (0, 1)}, central(sc)[:2])
    assert [len(records[k]["agents"]) for k in range(6)] == [6, 6, 5, 5, 5, 5]
    assert system.sup.bar.events.dropped == [{"process": "agent:5", "step": 2}]


def test_beacons_go_only_to_the_agents_within_r():
    """The medium links 0-1 and 1-2, not 0-2 (10 m > r): 4 beacons, none beyond r (a wrong
    superset from the medium is still dropped: tests/test_radio.py)."""
    raw = {"run": {"steps": 1}, "agents": {"positions": [[0.0, 0.0], [5.0, 0.0], [10.0, 0.0]],
                                           "sensing_radius_m": 2.5, "comm_radius_m": 6.0}}
    system = System(from_dict(raw), 0)
    system.run()
    done = system.sup.done[0]
    assert system.sent[("AgentPos", 0)] == 4
    assert [done[i].counters["beyond_radio"] for i in range(3)] == [0, 0, 0]
    assert list(done[0].mst) == [1] and list(done[2].mst) == [1]


def test_messages_of_a_later_step_are_held_and_earlier_ones_dropped():
    sc = load("scenarios/base.toml")
    params = Params.from_scenario(sc)
    a = AgentProtocol(0, tuple(sc.agents.positions[0]), params)
    early = m.AgentPos(3, 1, (0.0, 0.0))
    assert a.handle(round_of(3, 0), early) == []
    assert a.counters["held_future"] == 1
    start = m.StepStart(0, (), tuple(range(6)), (), (1, 2, 4))
    out = a.handle(round_of(0, 0), start)
    assert [s.dst for s in out] == [("agent", j) for j in (1, 2, 4)]  # the medium's links only
    assert all(isinstance(s.msg, m.AgentPos) for s in out)
    assert a.handle(round_of(0, 0), start) == []  # duplicate
    assert a.counters["stale"] == 1


def test_trajectories_match_what_targets_publish():
    sc = load("scenarios/base.toml")
    sup = ("supervisor", 0)
    got = [TargetProtocol.from_scenario(sc, t).handle(sup, 7000, m.StepPrepare(7))[0].msg.pos
           for t in range(sc.n_targets)]
    assert got == target_positions(sc, 7)
