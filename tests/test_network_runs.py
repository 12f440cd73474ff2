"""Integration: the network information model over Zenoh equals its centralised run.

Real processes on loopback (``supervisor.run.launch.run_distributed``): the base scenario, a
partly-unheard formation, the shipped out-of-range start, importance functions, and the base
scenario under injected loss, each compared with ``covtrack compare``'s rules (positions 1e-9,
MST, Voronoi, boundary flags, and the targets known and heard by every agent).
"""

from __future__ import annotations

import pytest

from covtrack.common.scenario.schema import load
from covtrack.runtime.router import free_port
from covtrack.supervisor.output.compare import compare_runs
from covtrack.supervisor.output.rundir import read_metrics, read_steps
from covtrack.supervisor.run.central import run_centralized
from covtrack.supervisor.run.distributed import Timeouts
from covtrack.supervisor.run.launch import run_distributed

pytestmark = pytest.mark.integration
NET = "tracking.information=network"
CASES = {
    "base": ("scenarios/base.toml", ["run.steps=12", NET]),
    "partly_unheard": ("scenarios/base.toml", ["run.steps=10", NET,
                                               "targets.formation.center=[2.0, 0.0]",
                                               "targets.motion.velocity_m_per_step=[0.6, 0.0]"]),
    "importance": ("scenarios/importance.toml", ["run.steps=8", NET]),
    "out_of_range": ("scenarios/out_of_range.toml", ["run.steps=10", NET]),
    "lossy": ("scenarios/base.toml", ["run.steps=8", NET, "faults.loss=0.2", "faults.seed=3",
                                      "faults.jitter_ms=5.0"]),
    "killed_relay": ("scenarios/base.toml", ["run.steps=8", NET,
                                             'faults.kill=["agent:4@step:3"]']),
    # retransmissions to the killed process must not stall the others (it hung before)
    "killed_under_loss": ("scenarios/base.toml", ["run.steps=8", NET, "faults.loss=0.1",
                                                  "faults.seed=4",
                                                  'faults.kill=["agent:2@step:4"]']),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_network_model_distributed_equals_centralised(case, tmp_path):
    path, overrides = CASES[case]
    sc = load(path, overrides)
    summary = run_distributed(sc, tmp_path / "dist", f"net{free_port()}", rerun="off",
                              progress=False, timeouts=Timeouts(step_s=60.0))
    assert summary["outcome"] == "completed", summary["error"]
    run_centralized(sc, tmp_path / "cent", rerun="off", progress=False)
    assert compare_runs(tmp_path / "dist", tmp_path / "cent") == []
    rows, recs = read_metrics(tmp_path / "dist"), read_steps(tmp_path / "dist")
    assert all(r["msgs_Rect"] == 0 and r["rects_sent"] == 0 for r in rows)
    assert all(r["msgs_Info"] > 0 for r in rows)
    assert all("known_targets" in a for rec in recs for a in rec["agents"])
    if case in ("partly_unheard", "out_of_range"):  # the premise: a target unknown at a step
        assert any(len({t for a in rec["agents"] for t in a["known_targets"]}) < sc.n_targets
                   for rec in recs)
    if case in ("killed_relay", "killed_under_loss"):
        who = "agent:4" if case == "killed_relay" else "agent:2"
        assert [e["process"] for e in summary["faults"]["lost"]] == [who]
    if case == "lossy":
        assert sum(r["msgs_lost"] for r in rows) > 0 and sum(r["msgs_retransmitted"]
                                                             for r in rows) > 0


def test_a_network_run_resumed_from_its_first_steps_equals_the_whole_run(tmp_path):
    from covtrack.supervisor.run.resume import resume

    sc = load("scenarios/base.toml", ["run.steps=8", NET])
    run = tmp_path / "dist"
    summary = run_distributed(sc, run, f"netres{free_port()}", rerun="off", progress=False,
                              timeouts=Timeouts(step_s=60.0))
    assert summary["outcome"] == "completed", summary["error"]
    whole = read_steps(run)
    lines = (run / "steps.jsonl").read_text().splitlines(keepends=True)
    (run / "steps.jsonl").write_text("".join(lines[:3]))  # as if the supervisor died at step 3
    summary = resume(run, rerun="off", progress=False)
    assert summary["outcome"] == "completed", summary["error"]
    assert read_steps(run) == whole


def test_the_cli_runs_the_network_model_and_compare_finds_it_equal(tmp_path):
    import subprocess
    import sys

    cli = [sys.executable, "-m", "covtrack"]
    for extra, rid in (([], "dist"), (["--centralized"], "cent")):
        done = subprocess.run([*cli, "run", "scenarios/base.toml", "--set",
                               "tracking.information=network", "--set", "run.steps=4",
                               *extra, "--rerun", "off", "--no-progress", "--out",
                               str(tmp_path), "--run-id", rid],
                              capture_output=True, text=True, timeout=240)
        assert done.returncode == 0, done.stderr
        assert done.stdout.startswith("completed: 4 steps"), done.stdout
    recs = read_steps(tmp_path / "dist")
    assert recs[0]["agents"][0]["known_targets"] == [0, 1, 4, 5, 8, 9]  # as the API test's
    same = subprocess.run([*cli, "compare", str(tmp_path / "dist"), str(tmp_path / "cent")],
                          capture_output=True, text=True, timeout=60)
    assert same.returncode == 0 and same.stdout.strip().endswith("equal"), same.stdout
