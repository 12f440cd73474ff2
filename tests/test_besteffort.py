"""Best-effort delivery (faults.delivery = "best-effort"): the channel is a pure function, the
distributed protocol (in memory, many schedules) equals the centralised simulator, zero loss
equals reliable delivery, the memory of stale messages, GHS on links both ends know."""

from __future__ import annotations

import dataclasses
import random

import networkx as nx
import numpy as np
import pytest

from covtrack.common.control.memory import Memory, receive
from covtrack.common.control.pipeline import links
from covtrack.common.geometry.mst import disk_graph
from covtrack.common.protocol.channel import Channel, delivered, drop, mutual
from covtrack.common.protocol.ghs import GhsNode
from covtrack.common.scenario.schema import FaultSpec, ScenarioError, load
from covtrack.common.types import SUPERVISOR
from tests.support.asyncnet import run
from tests.support.system import Crash, System, assert_same_run, central

BE = ['faults.delivery="best-effort"', "faults.loss=0.2", "faults.seed=1"]
NET = ['tracking.information="network"']


def _spec(**kw) -> FaultSpec:
    return dataclasses.replace(FaultSpec(), delivery="best-effort", **kw)


def _positions(records):
    return np.array([[a["pos"] for a in r["agents"]] for r in records])


# -- the channel ---------------------------------------------------------------------------

def test_the_channel_is_a_pure_function_of_seed_step_ends_and_kind():
    spec = _spec(loss=0.5)
    a, b = ("agent", 1), ("agent", 2)
    draws = [delivered(spec, 7, k, a, b, "AgentPos") for k in range(200)]
    assert draws == [delivered(spec, 7, k, a, b, "AgentPos") for k in range(200)]
    assert draws != [delivered(spec, 8, k, a, b, "AgentPos") for k in range(200)]
    assert draws != [delivered(spec, 7, k, b, a, "AgentPos") for k in range(200)]  # directed
    assert draws != [delivered(spec, 7, k, a, b, "Rect") for k in range(200)]
    channel = Channel.from_spec(dataclasses.replace(spec, seed=7))
    assert draws == [channel.delivered(k, a, b, "AgentPos") for k in range(200)]


def test_loss_and_deadline_drop_their_share_and_the_control_plane_is_never_dropped():
    n = 4000
    lossy = Channel.from_spec(_spec(loss=0.2))
    lost = sum(not lossy.delivered(k, ("agent", 0), ("agent", 1), "AgentPos") for k in range(n))
    assert 0.18 * n < lost < 0.22 * n
    late = Channel.from_spec(_spec(latency_ms=5.0, jitter_ms=10.0, deadline_ms=10.0))
    why = [late.why(k, ("target", 0), ("agent", 1), "TargetPos") for k in range(n)]
    assert set(why) == {"late", None} and 0.45 * n < why.count("late") < 0.55 * n
    for kind in ("StepStart", "StepPrepare", "Ghs", "Info", "Done", "Stop", "TargetRange"):
        assert all(lossy.delivered(k, SUPERVISOR, ("agent", 1), kind) for k in range(200))
    assert Channel.from_spec(FaultSpec(loss=0.9)) is None  # reliable: everything arrives
    assert delivered(FaultSpec(loss=0.9), 0, 0, ("agent", 0), ("agent", 1), "AgentPos")


def test_per_link_overrides_apply_as_in_the_link_layer():
    sc = load("scenarios/base.toml", [*BE, 'faults.links=[{src="agent:1", dst="agent:2", '
                                            'loss=0.95}]', "faults.loss=0.0"])
    model = Channel.from_spec(sc.faults).model
    hit = [drop(model, 0.0, k, ("agent", 1), ("agent", 2), "AgentPos") for k in range(300)]
    back = [drop(model, 0.0, k, ("agent", 2), ("agent", 1), "AgentPos") for k in range(300)]
    assert hit.count("lost") > 250 and back.count("lost") == 0


def test_bad_delivery_settings_are_one_line_naming_the_key():
    with pytest.raises(ScenarioError, match=r"faults\.delivery: must be reliable or best-effort"):
        load("scenarios/base.toml", ['faults.delivery="sometimes"'])
    with pytest.raises(ScenarioError, match=r"faults\.max_age_steps: must be >= 0"):
        load("scenarios/base.toml", ["faults.max_age_steps=-1"])
    with pytest.raises(ScenarioError, match=r"faults\.deadline_ms: must be >= 0"):
        load("scenarios/base.toml", ["faults.deadline_ms=-1.0"])


# -- memory -------------------------------------------------------------------------------

def _agent_rx(mem, k, max_age, expected, beacons, *, boundary, rect):
    """``receive`` of an agent that listens to no target."""
    return receive(mem, k, max_age, expected, beacons, wanted_targets=(), targets={},
                   boundary=boundary, rect=rect)


def test_a_missing_beacon_is_replaced_by_one_at_most_max_age_steps_old():
    mem = Memory({1: (3, (1.0, 0.0)), 2: (1, (2.0, 0.0))}, {}, None)
    got = _agent_rx(mem, 5, 2, [1, 2, 3], {3: (3.0, 0.0)}, boundary=False, rect=None)
    assert got.beacons == {1: (1.0, 0.0), 3: (3.0, 0.0)}  # 2 is 4 steps old: unheard
    assert (got.missing, got.stale, got.current) == (2, 1, frozenset({3}))
    assert got.memory.beacons[3] == (5, (3.0, 0.0)) and got.memory.beacons[1] == (3, (1.0, 0.0))
    never = _agent_rx(mem, 5, 0, [1, 2, 3], {3: (3.0, 0.0)}, boundary=False, rect=None)
    assert never.beacons == {3: (3.0, 0.0)} and never.stale == 0


def test_a_missing_rect_is_the_last_one_within_age_else_the_agent_is_not_a_boundary_agent():
    mem = Memory({}, {}, (4, (0.0, 1.0, 0.0, 1.0)))
    kept = _agent_rx(mem, 5, 1, [], {}, boundary=True, rect=None)
    assert kept.boundary and kept.rect == (0.0, 1.0, 0.0, 1.0)
    assert kept.memory.rect == (4, (0.0, 1.0, 0.0, 1.0))  # a reused copy keeps its age
    old = _agent_rx(kept.memory, 6, 1, [], {}, boundary=True, rect=None)
    assert not old.boundary and old.rect is None
    fresh = _agent_rx(mem, 5, 1, [], {}, boundary=True, rect=(2.0, 3.0, 0.0, 1.0))
    assert fresh.boundary and fresh.memory.rect == (5, (2.0, 3.0, 0.0, 1.0))


# -- runs ---------------------------------------------------------------------------------

@pytest.mark.parametrize("name, extra", [("base", []), ("importance", []), ("base", NET),
                                         ("base", ["faults.max_age_steps=3"]),
                                         ("importance", ["faults.max_age_steps=1"])],
                         ids=["base", "importance", "network", "base-age3", "importance-age1"])
def test_distributed_best_effort_equals_centralised_any_schedule(name, extra):
    sc = load(f"scenarios/{name}.toml", ["run.steps=10", *BE, *extra])
    ref = central(sc)
    assert sum(a["beacons_missing"] for r in ref for a in r["agents"]) > 0
    for seed in range(3):
        assert_same_run(System(sc, seed).run(), ref)


def test_same_seed_same_run_and_loss_changes_it():
    sc = load("scenarios/base.toml", ["run.steps=12", *BE])
    assert central(sc) == central(sc)
    once, again = System(sc, 0).run(), System(sc, 7).run()  # two schedules of the protocol
    assert_same_run(once, [again[k] for k in sorted(again)], tol=0.0)
    assert sum(a["beacons_missing"] for r in once.values() for a in r["agents"]) > 0
    other = central(load("scenarios/base.toml", ["run.steps=12", *BE, "faults.seed=2"]))
    reliable = central(load("scenarios/base.toml", ["run.steps=12"]))
    assert np.abs(_positions(central(sc)) - _positions(other)).max() > 0.1
    assert np.abs(_positions(central(sc)) - _positions(reliable)).max() > 0.1


@pytest.mark.parametrize("name, extra", [("base", []), ("importance", []), ("base", NET)],
                         ids=["base", "importance", "network"])
def test_zero_loss_best_effort_equals_reliable(name, extra):
    reliable = central(load(f"scenarios/{name}.toml", ["run.steps=10", *extra]))
    zero = ['faults.delivery="best-effort"', "faults.max_age_steps=2", *extra]
    sc = load(f"scenarios/{name}.toml", ["run.steps=10", *zero])
    best = central(sc)
    assert_same_run(dict(enumerate(best)), reliable, tol=0.0)
    assert all(a["beacons_missing"] == 0 for r in best for a in r["agents"])
    assert_same_run(System(sc, 0).run(), reliable)


def test_stale_beacons_are_used_and_change_the_run():
    fresh = central(load("scenarios/base.toml", ["run.steps=12", *BE]))
    aged = central(load("scenarios/base.toml", ["run.steps=12", *BE, "faults.max_age_steps=3"]))
    assert sum(a["beacons_stale"] for r in aged for a in r["agents"]) > 0
    assert all(a["beacons_stale"] == 0 for r in fresh for a in r["agents"])
    assert np.abs(_positions(fresh) - _positions(aged)).max() > 1e-6


def test_a_respawned_agent_without_memory_still_equals_centralised_when_nothing_is_reused():
    sc = load("scenarios/base.toml", ["run.steps=6", *BE])
    system = System(sc, 3, crashes=[Crash(("agent", 2), 3, 2)])
    assert_same_run(system.run(), central(sc))
    assert system.sup.bar.events.redone_steps == 1


# -- GHS on the links both ends know ---------------------------------------------------------

def _asymmetric(n: int, seed: int, loss: float) -> dict[int, dict]:
    """Each agent's GHS links: beacons delivered both ways (``channel.mutual``)."""
    rng = np.random.default_rng(seed)
    pts = {i: (float(x), float(y)) for i, (x, y) in
           enumerate(rng.uniform(0.0, 3.0 * np.sqrt(n), size=(n, 2)))}
    channel = Channel.from_spec(_spec(loss=loss, seed=seed))
    disk = disk_graph(pts, 6.0)
    adj = {}
    for i in pts:
        current = [j for j in disk[i] if channel.delivered(0, ("agent", j), ("agent", i),
                                                           "AgentPos")]
        adj[i] = links(i, pts[i], {j: pts[j] for j in mutual(channel, 0, i, current)})
    return adj


@pytest.mark.parametrize("batch", range(3))
def test_ghs_on_asymmetric_knowledge_builds_networkx_minimum_spanning_forest(batch):
    for case in range(40 * batch, 40 * batch + 40):
        n, loss = 2 + case % 25, (0.1, 0.3, 0.5)[case % 3]
        adj = _asymmetric(n, case, loss)
        assert all(adj[j][i] == w for i in adj for j, w in adj[i].items()), "ends disagree"
        g = nx.Graph()  # weights replaced by their rank: order-preserving, tie-free
        g.add_nodes_from(adj)
        rank = {w: n for n, w in enumerate(sorted({w for a in adj.values() for w in a.values()}))}
        g.add_edges_from((i, j, {"w": rank[w]}) for i in adj for j, w in adj[i].items())
        want = {(min(i, j), max(i, j)) for i, j, _ in nx.minimum_spanning_edges(
            g, weight="w", algorithm="kruskal", data=True)}
        for seed in range(3):
            nodes = {i: GhsNode(i, 0, adj[i]) for i in adj}
            wake = set(random.Random(seed).sample(sorted(adj), k=n // (seed + 1)))
            wake |= {min(c) for c in nx.connected_components(g) if not wake & c}
            run(nodes, 100 * case + seed, sorted(wake), link_sigma=1.0 + seed)
            assert all(nd.settled for nd in nodes.values()), f"case {case} seed {seed}"
            got = {(min(i, j), max(i, j)) for i, nd in nodes.items() for j in nd.tree_neighbours}
            assert got == want, f"case {case} seed {seed}"


def test_divergence_column_is_the_distance_to_the_reliable_run(tmp_path):
    """metrics.csv's divergence_m against the reliable run's own positions, by brute force."""
    import math

    from covtrack.supervisor.output.rundir import read_metrics, read_steps
    from covtrack.supervisor.run.central import run_centralized

    lossy = load("scenarios/base.toml", ["run.steps=12", 'faults.delivery="best-effort"',
                                         "faults.loss=0.3", "faults.seed=2"])
    reliable = load("scenarios/base.toml", ["run.steps=12"])
    run_centralized(lossy, tmp_path / "lossy", rerun="off", progress=False)
    run_centralized(reliable, tmp_path / "reliable", rerun="off", progress=False)
    got = [r["divergence_m"] for r in read_metrics(tmp_path / "lossy")]
    want = []
    for a, b in zip(read_steps(tmp_path / "lossy"), read_steps(tmp_path / "reliable"),
                    strict=True):
        ref = {x["id"]: x["pos"] for x in b["agents"]}
        want.append(sum(math.dist(x["pos"], ref[x["id"]]) for x in a["agents"])
                    / len(a["agents"]))
    assert got == pytest.approx(want, abs=1e-12) and max(got) > 0.1
    plain = read_metrics(tmp_path / "reliable")
    assert all(math.isnan(r["divergence_m"]) for r in plain)


def test_metrics_plot_has_the_true_connectivity_panel_from_metrics_csv_flags():
    from covtrack.supervisor.output.figure_series import diagnostics_figure as metrics_figure

    rows = [{"step": str(k), "connected": ("true", "false")[k % 3 == 2],
             "divergence_m": str(0.5 * k), "max_tree_link_ratio": "nan"} for k in range(9)]
    fig = metrics_figure(rows)
    axes = {ax.get_ylabel(): ax for ax in fig.axes if ax.axison}
    assert set(axes) == {"true r-disk graph connected", "distance to the reliable run [m]"}
    line = axes["true r-disk graph connected"].lines[0]
    assert list(line.get_ydata()) == [0.0 if k % 3 == 2 else 1.0 for k in range(9)]
    typed = metrics_figure([{"step": 0, "connected": True}, {"step": 1, "connected": False}])
    assert list(typed.axes[0].lines[0].get_ydata()) == [1.0, 0.0]


def test_tree_components_counts_the_parts_of_the_kept_forest(tmp_path):
    from covtrack.common.metrics import View, tree_components
    from covtrack.supervisor.output.rundir import read_metrics, read_steps
    from covtrack.supervisor.run.central import run_centralized

    pos = {i: (float(i), 0.0) for i in range(4)}
    def parts(edges):
        return tree_components(View(pos, [], None, 3.0, 6.0, "boundaries", 1.0, edges))
    assert [parts(()), parts(((0, 1), (2, 3))), parts(((0, 1), (1, 2), (2, 3)))] == [4, 2, 1]
    assert parts(((0, 1), (1, 9))) == 3  # an edge to an agent not in the step is ignored
    # with best effort the kept forest splits (a forest: parts = agents - edges) while the
    # true graph of this compact team stays connected
    run_centralized(load("scenarios/base.toml", ["run.steps=12", *BE]), tmp_path / "r",
                    rerun="off", progress=False)
    rows, recs = read_metrics(tmp_path / "r"), read_steps(tmp_path / "r")
    assert [r["tree_components"] for r in rows] == [
        len(rec["agents"]) - len(rec["mst_edges"]) for rec in recs]
    assert max(r["tree_components"] for r in rows) > 1 and all(r["connected"] for r in rows)


def test_a_constant_count_panel_has_whole_ticks():
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from covtrack.supervisor.output.figure_series import diagnostics_figure

    fig = diagnostics_figure([{"step": k, "beacons_stale": 0.0} for k in range(5)])
    FigureCanvasAgg(fig).draw()
    ax = fig.axes[0]
    lo, hi = ax.get_ylim()
    assert all(t == int(t) for t in ax.get_yticks() if lo <= t <= hi) and lo < 0.0 < hi


def test_distributed_equals_centralised_when_the_true_graph_splits():
    """Two targets separating at 20 % loss: the team disconnects (docs/robustness.md), and the
    protocol still gives the centralised run under three schedules."""
    from covtrack.common.geometry.mst import components

    sc = load("scenarios/separating.toml", ["run.steps=24", *BE])
    ref = central(sc)
    parts = [len(components(disk_graph({a["id"]: tuple(a["pos"]) for a in r["agents"]}, 6.0)))
             for r in ref]
    assert parts[0] == 1 and max(parts) > 1
    for seed in range(3):
        assert_same_run(System(sc, seed).run(), ref)
