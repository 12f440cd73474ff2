"""The covtrack command line: --version, the fault flags, the r < 2s warning, compare's exit
status, the run directory."""

from __future__ import annotations

import importlib.metadata
import json
import subprocess
import sys

import pytest

from covtrack.common.protocol.faults import FAULT_FIELDS
from covtrack.common.scenario.schema import ScenarioError, load
from covtrack.supervisor.cli import build_parser, fault_overrides
from tests.support.procs import ProcessWatch, default_sigint

CLI = [sys.executable, "-m", "covtrack"]


def _run(*args, cwd=None):
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=120, cwd=cwd)


def test_version_prints_the_installed_version():
    res = _run("--version")
    assert res.returncode == 0, res.stderr
    assert res.stdout == f"covtrack {importlib.metadata.version('covtrack')}\n"


def test_output_into_a_closed_pipe_ends_quietly_with_status_141():
    """``covtrack scenarios | head -1``: the reader gone is no error line (it was one, exit 2)."""
    import os

    r, w = os.pipe()
    os.close(r)  # no reader from the start: the first write fails with EPIPE
    res = subprocess.run([*CLI, "scenarios"], stdout=w, stderr=subprocess.PIPE, text=True,
                         timeout=120)
    os.close(w)
    assert (res.returncode, res.stderr) == (141, "")


def test_fault_flags_are_the_fault_fields_and_become_set_items():
    assert [f.flag for f in FAULT_FIELDS] == ["--loss", "--latency-ms", "--jitter-ms",
                                              "--duplicate", "--reorder"]
    args = build_parser().parse_args([
        "run", "s.toml", "--loss", "0.25", "--latency-ms", "3", "--jitter-ms", "1.5",
        "--duplicate", "0.1", "--reorder", "0.2", "--fault-seed", "7", "--policy", "drop",
        "--kill", "agent:1@step:2", "--kill", "agent:2@step:3"])
    assert fault_overrides(args) == [
        "faults.loss=0.25", "faults.latency_ms=3.0", "faults.jitter_ms=1.5",
        "faults.duplicate=0.1", "faults.reorder=0.2", "faults.seed=7", 'faults.policy="drop"',
        'faults.kill=["agent:1@step:2", "agent:2@step:3"]']
    assert fault_overrides(build_parser().parse_args(["run", "s.toml"])) == []
    sc = load("scenarios/base.toml", fault_overrides(args))
    assert (sc.faults.loss, sc.faults.latency_ms, sc.faults.reorder, sc.faults.seed) == (
        0.25, 3.0, 0.2, 7)


def test_fault_flags_have_short_metavars_and_state_the_range(capsys):
    with pytest.raises(SystemExit):
        build_parser().parse_args(["run", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for shown in ("--loss P", "--latency-ms MS", "--jitter-ms MS", "--duplicate P",
                  "--reorder P", "--fault-seed N", "--chaos-kill P", "--policy {respawn,drop}",
                  "lost; allowed [0, 0.95]", "frame; allowed [0, 10000] ms"):
        assert shown in text
    assert "FAULT_" not in text


def test_a_fault_flag_out_of_range_is_the_files_error():
    args = build_parser().parse_args(["run", "s.toml", "--latency-ms", "20000"])
    with pytest.raises(ScenarioError, match=r"faults\.latency_ms: must be in \[0, 10000\] ms, "
                                            r"got 20000\.0"):
        load("scenarios/base.toml", fault_overrides(args))


def test_r_below_2s_reduces_s_and_warns_in_one_line(tmp_path):
    res = _run("run", "scenarios/base.toml", "--centralized", "--set", "agents.comm_radius_m=5.0",
               "--set", "run.steps=2", "--out", str(tmp_path), "--run-id", "w", "--rerun", "off",
               "--no-progress")
    assert res.returncode == 0, res.stderr
    lines = [x for x in res.stderr.splitlines() if "warning" in x]
    assert len(lines) == 1 and "reduced from 3.0 m to r/2 = 2.5 m" in lines[0]
    summary = json.loads((tmp_path / "w" / "summary.json").read_text())
    assert summary["params"]["sensing_radius_m"] == 2.5
    assert summary["params"]["sensing_radius_requested_m"] == 3.0
    assert summary["warnings"] and "2.5" in summary["warnings"][0]


@pytest.mark.plots
def test_run_directory_holds_the_contract_files_and_refuses_reuse(tmp_path):
    args = ("run", "scenarios/base.toml", "--centralized", "--set", "run.steps=3", "--out",
            str(tmp_path), "--run-id", "r", "--no-progress")
    assert _run(*args).returncode == 0
    run = tmp_path / "r"
    for name in ("scenario.toml", "steps.jsonl", "metrics.csv", "summary.json",
                 "recording.rrd", "plots/final_layout.png"):
        assert (run / name).stat().st_size > 0, name
    summary = json.loads((run / "summary.json").read_text())
    assert summary["mode"] == "centralized" and summary["outcome"] == "completed"
    for key in ("sensing_radius_m", "comm_radius_m", "method", "area", "density_sigma2",
                "link_radius_m", "steps"):
        assert key in summary["params"]
    again = _run(*args)
    assert again.returncode == 2 and "already exists" in again.stderr
    assert "Traceback" not in again.stderr


def test_compare_exit_status(tmp_path):
    for rid, extra in (("a", []), ("b", []), ("c", ["--set", "agents.sensing_radius_m=2.9"])):
        assert _run("run", "scenarios/base.toml", "--centralized", "--set", "run.steps=3",
                    "--out", str(tmp_path), "--run-id", rid, "--rerun", "off", "--no-progress",
                    *extra).returncode == 0
    same = _run("compare", str(tmp_path / "a"), str(tmp_path / "b"))
    assert same.returncode == 0 and same.stdout.strip().endswith("equal")
    diff = _run("compare", str(tmp_path / "a"), str(tmp_path / "c"))
    assert diff.returncode == 1 and "differences" in diff.stdout


def _assert_no_orphans(procs: ProcessWatch, agents: int) -> None:
    """The run's processes, recorded by pid (tests.support.procs): its agents were among them,
    and none is alive any more."""
    procs.stop()
    assert len(procs.started_with("agent")) == agents, procs.started
    procs.assert_none_alive(grace_s=2.0)


def test_sigint_and_sigterm_stop_a_distributed_run_cleanly(tmp_path, request):
    import signal
    import time

    for sig in (signal.SIGINT, signal.SIGTERM):
        rid = f"stop{int(sig)}"
        procs = ProcessWatch().start()
        request.addfinalizer(procs.stop)  # the watch thread ends even if the test fails
        p = subprocess.Popen([*CLI, "run", "scenarios/base.toml", "--set", "run.steps=2000",
                              "--out", str(tmp_path), "--run-id", rid, "--rerun", "off",
                              "--no-progress"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True, preexec_fn=default_sigint)
        steps = tmp_path / rid / "steps.jsonl"
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and (not steps.exists() or not steps.read_text()):
            time.sleep(0.1)
        p.send_signal(sig)
        _, err = p.communicate(timeout=60)
        assert p.returncode == 130 and "interrupted" in err
        summary = json.loads((tmp_path / rid / "summary.json").read_text())
        assert summary["outcome"] == "interrupted" and summary["steps_completed"] >= 1
        _assert_no_orphans(procs, agents=6)  # all reaped by the time the CLI exits


@pytest.mark.parametrize("verb", ["agent", "target", "router"])
def test_a_process_verb_has_the_same_flags_alone_and_in_covtrack_help(verb, capsys):
    """``covtrack VERB --help`` (runtime.process_cli, no supervisor) and the same verb inside
    the full command line (supervisor.cli) are one parser."""
    res = _run(verb, "--help")
    with pytest.raises(SystemExit):
        build_parser().parse_args([verb, "--help"])
    assert res.returncode == 0 and res.stdout == capsys.readouterr().out
    assert "--secret-file FILE" in res.stdout and "--credentials-fd N" in res.stdout
