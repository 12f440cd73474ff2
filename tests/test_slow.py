"""Long suites, run with ``make test-slow`` (pytest -m slow): full-length distributed runs and
harsh faults, each compared with the centralised run."""

from __future__ import annotations

import pytest

from covtrack.common.scenario.schema import load
from covtrack.runtime.router import free_port
from covtrack.supervisor.output.compare import compare_runs
from covtrack.supervisor.run.central import run_centralized
from covtrack.supervisor.run.distributed import Timeouts
from covtrack.supervisor.run.launch import run_distributed

pytestmark = [pytest.mark.slow, pytest.mark.integration]


@pytest.mark.parametrize("name", ["base", "importance", "triangle", "crossing", "experiment"])
def test_full_length_distributed_run_equals_centralised(tmp_path, name):
    sc = load(f"scenarios/{name}.toml")
    summary = run_distributed(sc, tmp_path / "d", f"full{name}{free_port()}", rerun="off",
                              progress=False)
    assert summary["outcome"] == "completed", summary["error"]
    run_centralized(sc, tmp_path / "c", rerun="off", progress=False)
    assert compare_runs(tmp_path / "d", tmp_path / "c") == []


def test_forty_percent_loss_and_chaos_kills(tmp_path):
    sc = load("scenarios/base.toml", ["run.steps=10", "faults.loss=0.4", "faults.latency_ms=2.0",
                                      "faults.jitter_ms=8.0", "faults.duplicate=0.1",
                                      "faults.reorder=0.1", "faults.chaos_kill_prob=0.3",
                                      "faults.seed=11"])
    summary = run_distributed(sc, tmp_path / "d", f"harsh{free_port()}", rerun="off",
                              progress=False, timeouts=Timeouts(step_s=120.0))
    assert summary["outcome"] == "completed", summary["error"]
    assert summary["faults"]["lost"], "the chaos option killed nobody"
    run_centralized(sc, tmp_path / "c", rerun="off", progress=False)
    assert compare_runs(tmp_path / "d", tmp_path / "c") == []
