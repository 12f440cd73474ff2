"""Integration: real processes over Zenoh on loopback must equal the centralised run.

Each test starts a router, one process per agent and per target and the supervisor (through
``supervisor.run.launch.run_distributed``) on free 127.0.0.1 ports with multicast off, bounds every
wait, and checks that no child outlives the run.
"""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys
import threading
import time

import pytest

from covtrack.common.control.lloyd import Params
from covtrack.common.scenario.schema import from_dict, load
from covtrack.runtime.router import free_port
from covtrack.supervisor.output.compare import compare_runs
from covtrack.supervisor.output.rundir import read_metrics, read_steps
from covtrack.supervisor.run.central import run_centralized
from covtrack.supervisor.run.distributed import Timeouts
from covtrack.supervisor.run.launch import run_distributed
from tests.support.procs import ProcessWatch
from tests.support.system import beacon_pairs

pytestmark = pytest.mark.integration
FAST = Timeouts(startup_s=60.0, step_s=20.0)


def _short(sc, steps: int):
    return dataclasses.replace(sc, run=dataclasses.replace(sc.run, steps=steps))


def _both(sc, tmp_path, **kw):
    dist = tmp_path / "dist"
    summary = run_distributed(sc, dist, "t" + str(free_port()), rerun="off", progress=False,
                              timeouts=FAST, **kw)
    assert summary["outcome"] == "completed", summary.get("error")
    cent = tmp_path / "cent"
    run_centralized(sc, cent, rerun="off", progress=False)
    return dist, cent, summary


def _assert_no_orphans(run_dir, procs: ProcessWatch, sc) -> None:
    """The run started a router and one process per agent and per target (recorded by pid), none
    of them is alive now, and no log holds a traceback."""
    assert len(procs.started_with("router")) == 1, procs.started
    assert len(procs.started_with("agent")) == sc.n_agents, procs.started
    assert len(procs.started_with("target")) == sc.n_targets, procs.started
    procs.assert_none_alive()
    for log in (run_dir / "logs").glob("*.log"):
        assert "Traceback" not in log.read_text(), log.read_text()[-2000:]


def _pairs_within_r(run_dir, sc) -> list[int]:
    """Brute force: the ordered pairs within r by believed positions, step by step."""
    params = Params.from_scenario(sc)
    return [beacon_pairs(rec, params) for rec in read_steps(run_dir)]


def _check_radio_and_rects(run_dir, r):
    for rec in read_steps(run_dir):
        pos = {a["id"]: a["pos"] for a in rec["agents"]}
        for a in rec["agents"]:
            for j in set(a["voronoi"]) | set(a["mst"]):
                assert math.dist(a["pos"], pos[j]) <= r + 1e-9
    for row in read_metrics(run_dir):
        assert row["rects_to_non_boundary"] == 0
        assert row["rects_received"] == row["boundary_agents"] == row["rects_sent"]


def test_base_scenario_distributed_equals_centralised(tmp_path):
    sc = _short(load("scenarios/base.toml"), 25)
    with ProcessWatch() as procs:
        dist, cent, summary = _both(sc, tmp_path)
    assert compare_runs(dist, cent) == []
    assert summary["mode"] == "distributed" and summary["low_latency"] is False
    _check_radio_and_rects(dist, sc.agents.comm_radius_m)
    rows = read_metrics(dist)
    n = sc.n_agents
    assert [r["msgs_AgentPos"] for r in rows] == _pairs_within_r(dist, sc)  # the medium's links
    assert all(r["msgs_StepStart"] == n and r["msgs_Done"] == n for r in rows)
    assert all(r["msgs_acks"] == 0 and r["msgs_retransmitted"] == 0 for r in rows)  # no faults
    assert all(r["msgs_Ghs"] > 0 for r in rows)
    assert any(r["boundary_agents"] < sc.n_agents for r in rows) or sc.n_agents <= 6
    _assert_no_orphans(dist, procs, sc)


def test_importance_scenario_distributed_equals_centralised(tmp_path):
    sc = _short(load("scenarios/importance.toml"), 15)
    with ProcessWatch() as procs:
        dist, cent, _ = _both(sc, tmp_path)
    assert compare_runs(dist, cent) == []
    _assert_no_orphans(dist, procs, sc)
    assert all(r["rects_sent"] == 0 for r in read_metrics(dist))


def test_thirty_agents_distributed_equals_centralised(tmp_path):
    """A team of 30 (45 processes): boundary and interior agents, beacons only within r."""
    n = 30
    raw = {"run": {"name": "thirty", "steps": 6},
           "agents": {"count": n, "layout_spacing_m": 3.0, "layout_origin": [-26.0, -7.0]},
           "targets": {"formation": {"kind": "grid", "rows": 3, "cols": 4, "spacing_m": 2.0},
                       "motion": {"kind": "linear", "velocity_m_per_step": [0.3, 0.0]}}}
    sc = from_dict(raw)
    dist, cent, _ = _both(sc, tmp_path)
    assert compare_runs(dist, cent) == []
    _check_radio_and_rects(dist, sc.agents.comm_radius_m)
    rows = read_metrics(dist)
    assert any(0 < r["boundary_agents"] < n for r in rows)  # interior agents got no rectangle
    pairs = _pairs_within_r(dist, sc)
    assert [r["msgs_AgentPos"] for r in rows] == pairs and max(pairs) < n * (n - 1) // 2


def test_fixed_targets_distributed_equals_centralised(tmp_path):
    sc = _short(load("scenarios/fixed_targets.toml"), 15)
    dist, cent, _ = _both(sc, tmp_path)
    assert compare_runs(dist, cent) == []


def test_compare_detects_a_difference(tmp_path):
    sc = _short(load("scenarios/base.toml"), 3)
    a, b = tmp_path / "a", tmp_path / "b"
    run_centralized(sc, a, rerun="off", progress=False)
    moved = ((-9.0, -2.4), *sc.agents.positions[1:])
    run_centralized(dataclasses.replace(sc, agents=dataclasses.replace(sc.agents, positions=moved)),
                    b, rerun="off", progress=False)
    diffs = compare_runs(a, b)
    assert any(d.startswith("step 0: agent 0 pos") for d in diffs)
    assert compare_runs(a, a) == []


def test_two_runs_on_one_router_do_not_interfere(tmp_path):
    port = free_port()
    ep = f"tcp/127.0.0.1:{port}"
    router = subprocess.Popen([sys.executable, "-m", "covtrack", "router", "-l", ep],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        sc = _short(load("scenarios/base.toml"), 8)
        results = {}

        def go(name):
            results[name] = run_distributed(sc, tmp_path / name, f"run{name}{port}",
                                            connect=ep, rerun="off", progress=False,
                                            timeouts=FAST)

        threads = [threading.Thread(target=go, args=(n,)) for n in ("a", "b")]
        for t in threads:
            t.start()
        for t in threads:
            t.join(timeout=180)
        assert all(results[n]["outcome"] == "completed" for n in ("a", "b")), results
        run_centralized(sc, tmp_path / "c", rerun="off", progress=False)
        assert compare_runs(tmp_path / "a", tmp_path / "c") == []
        assert compare_runs(tmp_path / "b", tmp_path / "c") == []
        for n in ("a", "b"):
            assert all(r["msgs_rejected"] == 0 for r in read_metrics(tmp_path / n))
    finally:
        router.terminate()
        router.wait(timeout=10)


def test_missing_router_gives_a_clear_error_and_no_hang(tmp_path):
    port = free_port()  # nothing listens there
    sc = "scenarios/base.toml"
    t0 = time.monotonic()
    proc = subprocess.run(
        [sys.executable, "-m", "covtrack", "agent", "--run-id", "x", "--id", "0",
         "--scenario", sc, "-e", f"tcp/127.0.0.1:{port}", "--connect-timeout-ms", "1500"],
        capture_output=True, text=True, timeout=60)
    assert time.monotonic() - t0 < 30
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert f"127.0.0.1:{port}" in proc.stderr and "router" in proc.stderr


def test_a_process_that_fails_to_start_aborts_the_run_clearly(tmp_path, monkeypatch):
    import covtrack.supervisor.run.launch as launch

    real = launch.child_argv

    def broken(kind, run_id, pid, scenario, connect, *rest):
        argv = real(kind, run_id, pid, scenario, connect, *rest)
        if kind == "agent" and pid == 2:
            argv[argv.index("--scenario") + 1] = str(tmp_path / "missing.toml")
        return argv

    monkeypatch.setattr(launch, "child_argv", broken)
    sc = _short(load("scenarios/base.toml"), 3)
    t0 = time.monotonic()
    with ProcessWatch() as procs:
        summary = run_distributed(sc, tmp_path / "run", "broken" + str(free_port()),
                                  rerun="off", progress=False, timeouts=FAST)
    assert time.monotonic() - t0 < 60
    procs.assert_none_alive()  # an aborted run leaves nothing behind either
    assert summary["outcome"] == "aborted"
    assert "agent-2 exited with status 2" in summary["error"]
    assert "missing.toml" in summary["error"]


@pytest.mark.parametrize("name, overrides", [
    ("experiment", ["agents.noise_std_m=0.01"]),  # unicycles, safety radius, localisation noise
    ("expansion", []),  # static coverage, no target processes at all
])
def test_other_setups_distributed_equal_centralised(tmp_path, name, overrides):
    sc = load(f"scenarios/{name}.toml", ["run.steps=6", *overrides])
    dist, cent, _ = _both(sc, tmp_path)
    assert compare_runs(dist, cent) == []
    if name == "experiment":
        rec = read_steps(dist)[-1]
        assert all("heading" in a and "command" in a for a in rec["agents"])


def test_a_run_with_user_password_authentication(tmp_path):
    """--zenoh-config reaches the router and every client: an authenticated run is the same."""
    creds = tmp_path / "creds.txt"
    creds.write_text("robot:secret\n")
    conf = tmp_path / "auth.json5"
    conf.write_text('{transport: {auth: {usrpwd: {user: "robot", password: "secret", '
                    'dictionary_file: "' + str(creds) + '"}}}}\n')
    sc = _short(load("scenarios/base.toml"), 3)
    dist, cent, _ = _both(sc, tmp_path, zenoh_config_file=str(conf))
    assert compare_runs(dist, cent) == []
