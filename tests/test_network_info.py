"""The network information model: Q(k) and the targets gathered over the tree by the agents.

Checked against independent references: the saturation's result against a plain union over
every tree (any delivery order, message counts), ``tree_knowledge`` against networkx's connected
components, the distributed protocol (``tests.support.system``, any schedule, crashes) against
the centralised simulator in the same model, and the network model against the service model
when every target is heard.
"""

from __future__ import annotations

import random

import networkx as nx
import pytest

from covtrack.common.centralized import target_positions
from covtrack.common.control.knowledge import Known, record_rect, tree_knowledge
from covtrack.common.control.lloyd import Params, believed_position
from covtrack.common.protocol.convergecast import Saturation
from covtrack.common.scenario.schema import from_dict, load
from tests.support.system import Crash, System, assert_same_run, central

NET = ["tracking.information=network"]
BASE = load("scenarios/base.toml", ["run.steps=12", *NET])
# every target within r of some agent at every step: r = 20 m around a 6 m x 4 m formation
HEARD = load("scenarios/base.toml", ["run.steps=10", "agents.comm_radius_m=20.0"])
IMPORTANCE = from_dict({
    "run": {"steps": 8}, "agents": {"count": 7, "layout_spacing_m": 2.5},
    "tracking": {"method": "importance", "area": [-5.0, 15.0, -5.0, 15.0],
                 "information": "network"},
    "targets": {"formation": {"kind": "grid", "rows": 2, "cols": 2, "center": [6.0, 5.0]},
                "motion": {"kind": "linear", "velocity_m_per_step": [0.2, 0.1]}}})
# half the formation is out of everyone's range at the start and moves away
AWAY = ["run.steps=10", "targets.motion.velocity_m_per_step=[0.6, 0.0]",
        "targets.formation.center=[2.0, 0.0]"]
PARTLY = load("scenarios/base.toml", [*AWAY, *NET])
# the shipped partly-unheard start: one target of twelve heard at step 0, all from step 14
OUT_OF_RANGE = load("scenarios/out_of_range.toml", ["run.steps=16", *NET])


def _random_tree(rng: random.Random, n: int) -> nx.Graph:
    g = nx.Graph()
    g.add_nodes_from(range(n))
    for i in range(1, n):
        g.add_edge(i, rng.randrange(i))
    return g


def _own(rng: random.Random, where: dict) -> Known:
    """An agent's own knowledge: its belief and two of the targets at ``where``."""
    heard = [(t, where[t]) for t in rng.sample(sorted(where), 2)]
    return Known.own((rng.uniform(-5, 5), rng.uniform(-5, 5)), heard)


@pytest.mark.parametrize("seed", range(40))
def test_saturation_gives_every_agent_the_union_in_any_order(seed):
    rng = random.Random(seed)
    g = _random_tree(rng, rng.randrange(1, 12))
    where = {t: (rng.uniform(-9, 9), rng.uniform(-9, 9)) for t in range(8)}
    own = {i: _own(rng, where) for i in g}
    nodes = {i: Saturation(own[i], g[i]) for i in g}
    queue = [(i, p) for i in g for p in nodes[i].start()]
    sent = len(queue)
    while queue:  # deliver in a random order (FIFO per link is not needed)
        src, part = queue.pop(rng.randrange(len(queue)))
        out = nodes[part.dst].handle(src, part.final, part.known)
        queue += [(part.dst, p) for p in out]
        sent += len(out)
    xs = [v for k in own.values() for v in (k.rect[0], k.rect[1])]
    ys = [v for k in own.values() for v in (k.rect[2], k.rect[3])]
    targets = {t: p for k in own.values() for t, p in k.targets}
    for node in nodes.values():
        assert node.result is not None
        assert node.result.rect == (min(xs), max(xs), min(ys), max(ys))
        assert dict(node.result.targets) == targets
    assert sent == (2 * len(g) - 2 if len(g) > 1 else 0)


def test_saturation_rejects_parts_it_cannot_expect():
    node = Saturation(Known.own((0.0, 0.0), []), [1, 2])
    k = Known.own((1.0, 1.0), [])
    with pytest.raises(ValueError, match="not a tree neighbour"):
        node.handle(5, False, k)
    with pytest.raises(ValueError, match="not where we sent up"):
        node.handle(1, True, k)
    assert [p.dst for p in node.handle(1, False, k)] == [2]
    with pytest.raises(ValueError, match="second part"):
        node.handle(1, False, k)


@pytest.mark.parametrize("seed", range(10))
def test_tree_knowledge_is_the_union_over_each_component(seed):
    rng = random.Random(seed)
    g = nx.union(_random_tree(rng, 5), _random_tree(rng, 4), rename=("a", "b"))
    g = nx.convert_node_labels_to_integers(g)
    beliefs = {i: (rng.uniform(-10, 10), rng.uniform(-10, 10)) for i in g}
    targets = {t: (rng.uniform(-10, 10), rng.uniform(-10, 10)) for t in range(6)}
    own, known = tree_knowledge(beliefs, {i: list(g[i]) for i in g}, targets, 4.0)
    for comp in nx.connected_components(g):
        heard = {t for t, o in targets.items() for i in comp
                 if ((o[0] - beliefs[i][0]) ** 2 + (o[1] - beliefs[i][1]) ** 2) <= 16.0}
        pts = [beliefs[i] for i in comp] + [targets[t] for t in heard]
        rect = (min(p[0] for p in pts), max(p[0] for p in pts),
                min(p[1] for p in pts), max(p[1] for p in pts))
        for i in comp:
            assert known[i].rect == rect and set(known[i].target_ids) == heard


def test_record_rect_takes_the_rect_most_agents_know():
    a, b = (0.0, 1.0, 0.0, 1.0), (5.0, 6.0, 5.0, 6.0)
    assert record_rect({0: a, 1: b, 2: b}) == b
    assert record_rect({0: a, 1: b}) == a  # a tie: the lowest agent id's
    assert record_rect({0: None}) is None


def test_network_equals_service_when_every_target_is_heard():
    service = central(HEARD)
    network = central(load("scenarios/base.toml", ["run.steps=10", "agents.comm_radius_m=20.0",
                                                   *NET]))
    for rec in network:  # the premise, checked: every agent's tree knew every target
        assert all(a["known_targets"] == list(range(12)) for a in rec["agents"])
    for rec in network:  # the keys only the network model writes
        for a in rec["agents"]:
            for key in ("known_targets", "heard_targets", "rect"):
                a.pop(key)
    assert_same_run(dict(enumerate(network)), service, tol=0.0)


def test_an_unheard_target_is_unknown_and_changes_the_run():
    network, service = central(PARTLY), central(load("scenarios/base.toml", AWAY))
    params = Params.from_scenario(PARTLY)
    first = network[0]
    b = {a["id"]: believed_position(tuple(a["pos"]), params, 0, a["id"]) for a in first["agents"]}
    o = dict(enumerate(target_positions(PARTLY, 0)))
    hear = {t for t, p in o.items() for q in b.values()
            if (p[0] - q[0]) ** 2 + (p[1] - q[1]) ** 2 <= params.comm_radius ** 2}
    assert 0 < len(hear) < 12  # the premise: part of the formation is out of range
    assert all(set(a["known_targets"]) == hear for a in first["agents"])
    assert first["rect"] != service[0]["rect"]


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("name", ["base", "importance", "partly", "out_of_range"])
def test_distributed_network_model_equals_centralised_any_schedule(name, seed):
    sc = {"base": BASE, "importance": IMPORTANCE, "partly": PARTLY,
          "out_of_range": OUT_OF_RANGE}[name]
    system = System(sc, seed, link_sigma=2.0)
    got, ref = system.run(), central(sc)
    assert_same_run(got, ref)
    if name == "out_of_range":  # the premise: one target heard at step 0, all twelve later
        assert [len(a["known_targets"]) for a in ref[0]["agents"]] == [1] * 6
        assert all(len(a["known_targets"]) == 12 for a in ref[-1]["agents"])
    assert system.sup.end.error is None
    assert system.sent[("Info", 3)] > 0 and system.sent[("Rect", 3)] == 0


def _kinds_taken(sc, who, step: int, seed: int) -> list[str]:
    """The kinds of the messages ``who`` takes in ``step`` of an undisturbed run."""
    system = System(sc, seed)
    proc, kinds = system.procs[who], []
    handle = proc.handle

    def spy(src, wire):
        if wire.msg.step == step:
            kinds.append(wire.msg.KIND)
        return handle(src, wire)

    proc.handle = spy
    system.run()
    return kinds


@pytest.mark.parametrize("part", [0, 1, -1])
def test_a_relay_killed_mid_saturation_is_respawned_and_the_run_is_unchanged(part):
    who = ("agent", 4)  # inside the tree of the base layout: a relay of the saturation
    kinds = _kinds_taken(BASE, who, 5, seed=1)
    infos = [n + 1 for n, kind in enumerate(kinds) if kind == "Info"]
    assert len(infos) >= 2  # the premise: agent 4 relays (it hears from 2+ tree neighbours)
    system = System(BASE, 1, crashes=[Crash(who, 5, infos[part])])
    assert_same_run(system.run(), central(BASE))
    assert [e["process"] for e in system.sup.bar.events.lost] == ["agent:4"]
    assert system.sup.bar.events.redone_steps == 1


def test_the_api_runs_the_network_model_and_the_record_says_what_was_known(tmp_path):
    import covtrack

    run = covtrack.simulate("scenarios/base.toml", {"tracking.information": "network",
                                                    "run.steps": 2}, out=tmp_path)
    first = run.steps[0]
    # by hand: targets (row-major ids) at x in {-3, -1, 1, 3}, y in {-2, 0, 2}; the agents'
    # front column x = -6.5, y in {-2.5, 0, 2.5} reaches x = -1 (5.5 m across, <= 5.85 m) but
    # not x = 1 (7.5 m): columns 0 and 1 are heard
    assert all(a["known_targets"] == [0, 1, 4, 5, 8, 9] for a in first["agents"])
    assert first["rect"] == [-9.0, -1.0, -2.5, 2.5]  # the agents and the 6 targets they heard
    assert run.steps == central(load("scenarios/base.toml", ["run.steps=2", *NET]))
