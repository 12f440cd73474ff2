"""Faults: lossy links, crashes, a dead supervisor, a hung agent, hostile input — real processes.

Every run must still equal the centralised reference (positions within 1e-9, identical MST and
Voronoi sets).  Processes run on 127.0.0.1 with free ports; every wait is bounded; every
process started here is killed in ``finally``.
"""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import msgpack
import pytest

from covtrack.common.protocol import messages as m
from covtrack.common.protocol import topics
from covtrack.common.protocol.link import round_of
from covtrack.common.scenario.schema import load
from covtrack.runtime.router import free_port
from covtrack.supervisor.output.compare import compare_runs
from covtrack.supervisor.output.rundir import read_metrics, read_steps
from covtrack.supervisor.run.central import run_centralized
from covtrack.supervisor.run.distributed import Timeouts
from covtrack.supervisor.run.launch import run_distributed
from tests.support.hooks import during_steps
from tests.support.procs import ProcessWatch

pytestmark = pytest.mark.integration
CLI = [sys.executable, "-m", "covtrack"]


def _base(steps: int, *overrides: str):
    return load("scenarios/base.toml", [f"run.steps={steps}", *overrides])


def _reference(sc, tmp_path: Path) -> Path:
    out = tmp_path / "central"
    run_centralized(sc, out, rerun="off", progress=False)
    return out


def _pids(pattern: str) -> list[int]:
    res = subprocess.run(["pgrep", "-f", pattern], capture_output=True, text=True)
    return [int(p) for p in res.stdout.split()]


def _assert_no_orphans(run_dir: Path, procs: ProcessWatch, grace_s: float = 10.0) -> None:
    """No process recorded by the watch (by pid, see tests.support.procs) is still running, and
    no log of the run holds a traceback."""
    procs.stop()
    procs.assert_none_alive(grace_s)
    for log in (run_dir / "logs").glob("*.log"):
        assert "Traceback" not in log.read_text(), log.name


def _wait(pred, timeout: float, what: str):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = pred()
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def _lines(path: Path) -> int:
    try:
        return sum(1 for line in path.read_text().splitlines() if line.strip())
    except FileNotFoundError:
        return 0


def test_lossy_slow_duplicating_reordering_links_give_the_same_run(tmp_path):
    sc = _base(6, "faults.loss=0.2", "faults.latency_ms=1.0", "faults.jitter_ms=19.0",
               "faults.duplicate=0.05", "faults.reorder=0.05", "faults.seed=7")
    summary = run_distributed(sc, tmp_path / "dist", "lossy" + str(free_port()), rerun="off",
                              progress=False, timeouts=Timeouts(step_s=60.0))
    assert summary["outcome"] == "completed", summary["error"]
    assert compare_runs(tmp_path / "dist", _reference(sc, tmp_path)) == []
    rows = read_metrics(tmp_path / "dist")
    lost = sum(r["msgs_lost"] for r in rows)
    sent = sum(r[k] for r in rows for k in r if k.startswith("msgs_") and k[5:6].isupper())
    assert 0.1 < lost / (sent + sum(r["msgs_acks"] for r in rows)) < 0.35
    assert sum(r["msgs_retransmitted"] for r in rows) > 0


def test_an_agent_killed_mid_run_is_respawned_and_the_run_is_unchanged(tmp_path, capsys):
    sc = _base(8, 'faults.kill=["agent:3@step:4", "target:5@step:6"]')
    with ProcessWatch() as procs:
        summary = run_distributed(sc, tmp_path / "dist", "kill" + str(free_port()),
                                  rerun="off", progress=False, timeouts=Timeouts(step_s=30.0))
    assert summary["outcome"] == "completed", summary["error"]
    assert len(procs.started_with("agent", "--id 3")) == 2  # the killed one and its respawn
    _assert_no_orphans(tmp_path / "dist", procs)
    lost = [e["process"] for e in summary["faults"]["lost"]]
    assert lost == ["agent:3", "target:5"]
    assert summary["faults"]["redone_steps"] == 2
    for key in ("lost", "respawned"):  # the step each cut, and when since the run started
        events = summary["faults"][key]
        assert [(e["process"], e["step"]) for e in events] == [("agent:3", 4), ("target:5", 6)]
        assert 0 < events[0]["since_start_s"] < events[1]["since_start_s"] < summary[
            "total_wall_s"]
    err = capsys.readouterr().err.splitlines()  # one line each, with the bar off too
    assert [e for e in err if e.startswith("covtrack: step ")] == [
        "covtrack: step 4: agent:3 lost",
        "covtrack: step 4: agent:3 respawned at ({:.3f}, {:.3f}); the step is redone".format(
            *_agent(read_steps(tmp_path / "dist")[4], 3)["pos"]),
        "covtrack: step 6: target:5 lost",
        "covtrack: step 6: target:5 respawned; the step is redone"]
    assert compare_runs(tmp_path / "dist", _reference(sc, tmp_path)) == []


def _agent(record: dict, i: int) -> dict:
    (a,) = (a for a in record["agents"] if a["id"] == i)
    return a


def test_drop_policy_goes_on_without_the_lost_agent(tmp_path):
    sc = _base(6, 'faults.kill=["agent:5@step:2"]', 'faults.policy="drop"')
    summary = run_distributed(sc, tmp_path / "dist", "drop" + str(free_port()), rerun="off",
                              progress=False, timeouts=Timeouts(step_s=30.0))
    assert summary["outcome"] == "completed", summary["error"]
    (dropped,) = summary["faults"]["dropped"]
    assert (dropped["process"], dropped["step"]) == ("agent:5", 2)
    assert 0 < dropped["since_start_s"] < summary["total_wall_s"]
    recs = read_steps(tmp_path / "dist")
    assert [len(r["agents"]) for r in recs] == [6, 6, 5, 5, 5, 5]


def test_a_killed_supervisor_is_resumed_to_the_uninterrupted_run(tmp_path, request):
    run_id = "resume" + str(free_port())
    steps = 40  # long enough that the kill lands mid-run
    cmd = [*CLI, "run", "scenarios/base.toml", "--set", f"run.steps={steps}", "--out",
           str(tmp_path), "--run-id", run_id, "--rerun", "off", "--no-progress"]
    procs = ProcessWatch().start()
    request.addfinalizer(procs.stop)  # the watch thread ends even if the test fails
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    run_dir = tmp_path / run_id
    try:
        _wait(lambda: _lines(run_dir / "steps.jsonl") >= 5, 60, "5 completed steps")
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
        # every child notices its supervisor is gone and exits by itself
        assert len(procs.started_with("agent", run_id)) == 6, procs.started
        procs.assert_none_alive(grace_s=15)
        done_before = _lines(run_dir / "steps.jsonl")
        assert 5 <= done_before < steps
        res = subprocess.run([*CLI, "resume", str(run_dir), "--rerun", "off", "--no-progress"],
                             capture_output=True, text=True, timeout=120)
        assert res.returncode == 0, res.stderr[-2000:]
        _assert_no_orphans(run_dir, procs)  # the resumed run's children are gone too
    finally:
        procs.stop()
        procs.kill_survivors()
    sc = _base(steps)
    assert compare_runs(run_dir, _reference(sc, tmp_path)) == []
    assert len(read_metrics(run_dir)) == steps
    assert json.loads((run_dir / "summary.json").read_text())["outcome"] == "completed"


def test_a_hung_agent_is_detected_after_the_lease(tmp_path):
    run_id = "hung" + str(free_port())
    sc = _base(10)
    stopped: list[float] = []

    def stop_agent(k: int, _run) -> None:
        if k == 4 and not stopped:
            (pid,) = _pids(f"agent --run-id {run_id} --id 2 ")
            os.kill(pid, signal.SIGSTOP)
            stopped.append(time.time())

    with during_steps(stop_agent):
        summary = run_distributed(sc, tmp_path / "dist", run_id, rerun="off", progress=False,
                                  timeouts=Timeouts(step_s=30.0))
    assert summary["outcome"] == "completed", summary["error"]
    (lost,) = summary["faults"]["lost"]
    assert lost["process"] == "agent:2"
    detection = lost["time"] - stopped[0]
    # the 1 s lease, plus 2 s for a loaded machine: far from the 30 s step timeout's detection
    assert 0.0 < detection <= sc.faults.lease_ms / 1000 + 2.0, detection
    assert compare_runs(tmp_path / "dist", _reference(sc, tmp_path)) == []


def _malformed(rng: random.Random, n_agents: int, stale_round: int | None) -> bytes:
    """One hostile payload: random bytes, wrong kinds, NaN, huge arrays, unknown ids, stale.

    None is a valid frame of a live round: that would be spoofing, which a link layer without
    authentication cannot tell from the real sender (not what this test is about).
    """
    kind = rng.randrange(7)
    if kind == 5 and stale_round is None:
        kind = 0
    if kind == 0:
        return rng.randbytes(rng.randrange(1, 200))
    if kind == 1:  # a valid message that is not a frame, straight onto an inbox
        return m.encode(m.AgentPos(rng.randrange(50), rng.randrange(n_agents), (1.0, 2.0)))
    if kind == 2:  # NaN inside the payload of a frame of a round that never comes
        inner = msgpack.packb([m.SCHEMA_VERSION, "AgentPos", 1, 0, [float("nan"), 0.0]])
        return m.encode(m.Frame(10**15, "agent", 0, "agent", 1, rng.randrange(10**6), inner))
    if kind == 3:  # huge array
        return msgpack.packb([m.SCHEMA_VERSION, "Frame", *([0] * 50_000)])
    if kind == 4:  # unknown id
        return msgpack.packb([m.SCHEMA_VERSION, "Frame", 1, "agent", 999, "agent", 0, 0, b"x"])
    if kind == 5:  # a well-formed frame of a round that is over
        return m.encode(m.Frame(stale_round, "supervisor", 0, "agent", rng.randrange(n_agents),
                                rng.randrange(20), m.encode(m.StepStart(0, (), (0,)))))
    return msgpack.packb([m.SCHEMA_VERSION, "Nope", 1, 2, 3])  # unknown kind


def test_ten_thousand_malformed_payloads_change_nothing(tmp_path, request):
    import threading

    import zenoh

    from covtrack.runtime.session import client_config, open_session

    sc = _base(80, "faults.latency_ms=2.0")  # 80 steps: the spray below has 10 000 out by step 40
    port = free_port()
    ep = f"tcp/127.0.0.1:{port}"
    run_id = "spray" + str(port)
    procs = ProcessWatch().start()
    request.addfinalizer(procs.stop)  # the watch thread ends even if the test fails
    router = subprocess.Popen([*CLI, "router", "-l", ep], stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)
    sent = [0]
    stop = threading.Event()

    def spray() -> None:
        rng = random.Random(1)
        keys = [topics.inbox(run_id, "agent", i) for i in range(sc.n_agents)]
        keys += [topics.inbox(run_id, "supervisor", 0), topics.inbox(run_id, "target", 0)]
        with open_session(client_config([ep])) as session:
            pubs = [session.declare_publisher(k, congestion_control=zenoh.CongestionControl.BLOCK)
                    for k in keys]
            stale, done = None, 0
            while sent[0] < 40_000 and not stop.is_set():
                if sent[0] % 100 == 0:
                    done = _lines(tmp_path / "dist" / "steps.jsonl")
                    stale = round_of(done - 2, 0) if done >= 3 else None
                pubs[rng.randrange(len(pubs))].put(_malformed(rng, sc.n_agents, stale))
                sent[0] += 1
                # Paced by the run's steps, not the clock: 250 per step done, so 10 000 are out
                # by step 40 of 80 however fast the steps go; ahead of that pace it rests.
                if sent[0] % 40 == 0 and sent[0] >= 250 * (done + 1):
                    time.sleep(0.01)

    def hold(k: int, _run) -> None:
        """Step 60 of 80 waits (up to 20 s) until 10 000 are out: the pace above keeps up with
        the steps on a fast machine, and on a slow one the run would end first (9 938 were out
        at the end of one run with plots off)."""
        deadline = time.monotonic() + 20.0
        while k == 60 and sent[0] < 10_000 and time.monotonic() < deadline:
            time.sleep(0.01)

    sprayer = threading.Thread(target=spray)
    try:
        sprayer.start()
        with during_steps(hold):
            summary = run_distributed(sc, tmp_path / "dist", run_id, connect=ep, rerun="off",
                                      progress=False, timeouts=Timeouts(step_s=30.0))
        during_run = sent[0]
        stop.set()
        sprayer.join(timeout=30)
    finally:
        stop.set()
        router.terminate()
        router.wait(timeout=10)
    assert during_run >= 10_000, during_run
    assert summary["outcome"] == "completed", summary["error"]
    rows = read_metrics(tmp_path / "dist")
    rejected = sum(r["msgs_rejected"] + r["msgs_stale"] for r in rows)
    assert rejected > 1000
    assert compare_runs(tmp_path / "dist", _reference(sc, tmp_path)) == []
    assert len(procs.started_with("agent", run_id)) == sc.n_agents
    _assert_no_orphans(tmp_path / "dist", procs)  # the router started here included


def test_resume_cuts_a_torn_record_and_the_extra_metrics_row(tmp_path):
    """A supervisor killed while writing: steps.jsonl ends in a torn line, metrics.csv has one
    row more than the complete records; resume makes them agree before it goes on."""
    from covtrack.supervisor.run.resume import truncate_to_complete

    sc = _base(4)
    run = tmp_path / "run"
    run_centralized(sc, run, rerun="off", progress=False)
    lines = (run / "steps.jsonl").read_text().splitlines(keepends=True)
    (run / "steps.jsonl").write_text("".join(lines[:2]) + lines[2][:40])  # torn third record
    records = truncate_to_complete(run)
    assert [r["step"] for r in records] == [0, 1]
    assert len(read_metrics(run)) == 2
    assert (run / "steps.jsonl").read_text() == "".join(lines[:2])


def test_importance_with_a_respawned_agent_and_target(tmp_path):
    """With importance functions targets send to agents too, and the next step's positions are
    asked for in advance: a respawned process must still get a clean round."""
    sc = load("scenarios/importance.toml",
              ["run.steps=7", 'faults.kill=["agent:2@step:3", "target:4@step:5"]'])
    summary = run_distributed(sc, tmp_path / "dist", "imp" + str(free_port()), rerun="off",
                              progress=False, timeouts=Timeouts(step_s=30.0))
    assert summary["outcome"] == "completed", summary["error"]
    assert [e["process"] for e in summary["faults"]["lost"]] == ["agent:2", "target:4"]
    assert compare_runs(tmp_path / "dist", _reference(sc, tmp_path)) == []
