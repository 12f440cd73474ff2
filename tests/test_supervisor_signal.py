"""``covtrack supervisor`` stopped by SIGTERM (``docker stop``, ``docker compose down``) ends
as Ctrl-C ends it: the robots are told to stop, summary.json says ``interrupted``, and the
recording holds every step of steps.jsonl (its buffered rows are sent before the exit).  A
Ctrl-C after its last step is not lost: completed, ``interrupted: true``, exit status 130.

Router, robots and supervisor are separate processes on loopback, as on several hosts."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from covtrack.runtime.router import free_port
from tests.support.procs import default_sigint
from tests.support.split import base_scenario, steps_written
from tests.test_rerun_sink import temporal_steps

ROOT = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-m", "covtrack"]


def _spawn(logs: Path, name: str, *args: str, env: dict | None = None) -> subprocess.Popen:
    with open(logs / f"{name}.log", "wb") as log:
        return subprocess.Popen([*CLI, *args], cwd=ROOT, stdout=log, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, start_new_session=True,
                                env=None if env is None else {**os.environ, **env},
                                preexec_fn=default_sigint)


def _start(tmp_path: Path, run_id: str, steps: int = 2000,
           env: dict | None = None) -> tuple[subprocess.Popen, list[subprocess.Popen]]:
    sc, scenario = base_scenario(tmp_path, steps)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    logs = tmp_path / "logs"
    logs.mkdir()
    procs = [_spawn(logs, "router", "router", "-l", endpoint)]
    for kind, n in (("agent", sc.n_agents), ("target", sc.n_targets)):
        procs += [_spawn(logs, f"{kind}-{i}", kind, "--run-id", run_id, "--id", str(i),
                         "--scenario", str(scenario), "-e", endpoint,
                         "--connect-timeout-ms", "30000") for i in range(n)]
    sup = _spawn(logs, "supervisor", "supervisor", str(scenario), "--run-id", run_id,
                 "--out", str(tmp_path / "runs"), "-e", endpoint, "--rerun", "file",
                 "--no-progress", env=env)
    return sup, procs


def _log(tmp_path: Path, name: str) -> str:
    return (tmp_path / "logs" / f"{name}.log").read_text(errors="replace")[-3000:]


def test_sigterm_ends_covtrack_supervisor_as_ctrl_c_with_its_recording_whole(tmp_path):
    sup, procs = _start(tmp_path, "term")
    out = tmp_path / "runs" / "term"
    try:
        deadline = time.monotonic() + 90
        while steps_written(out / "steps.jsonl") < 5:
            assert sup.poll() is None, _log(tmp_path, "supervisor")
            assert time.monotonic() < deadline, _log(tmp_path, "supervisor")  # 5 steps in 90 s
            time.sleep(0.1)
        sup.send_signal(signal.SIGTERM)
        code = sup.wait(timeout=60)
        assert code == 130, _log(tmp_path, "supervisor")
        summary = json.loads((out / "summary.json").read_text())
        assert summary["outcome"] == "interrupted"
        written = [json.loads(line)["step"] for line in (out / "steps.jsonl").open()]
        assert summary["steps_completed"] == len(written) >= 5
        recorded = temporal_steps(out / "recording.rrd")
        agent0 = next(steps for path, steps in recorded.items() if path.endswith("agents/0"))
        assert agent0 >= set(written), (sorted(agent0)[-3:], written[-3:])
        for p in procs[1:]:  # the robots were told to stop: they end by themselves
            p.wait(timeout=30)  # TimeoutExpired if one did not
    finally:
        for p in (sup, *procs):
            if p.poll() is None:
                p.kill()
                p.wait()


@pytest.mark.slow
def test_a_sigint_after_the_last_step_of_covtrack_supervisor_is_not_lost(tmp_path):
    sup, procs = _start(tmp_path, "last", steps=5, env={"COVTRACK_PLOTS": "on"})
    out = tmp_path / "runs" / "last"
    try:
        deadline = time.monotonic() + 90
        while steps_written(out / "steps.jsonl") < 5:
            assert sup.poll() is None, _log(tmp_path, "supervisor")
            assert time.monotonic() < deadline, _log(tmp_path, "supervisor")
            time.sleep(0.002)
        sup.send_signal(signal.SIGINT)  # the plots take seconds: it lands before the report
        sent = time.monotonic()
        code = sup.wait(timeout=60)
        log = _log(tmp_path, "supervisor")
        assert (code, time.monotonic() - sent < 2.0) == (130, True), log
        summary = json.loads((out / "summary.json").read_text())
        assert (summary["outcome"], summary["interrupted"]) == ("completed", True), log
        assert summary["steps_completed"] == 5
        assert "Traceback" not in log
        assert [line for line in log.splitlines() if line.startswith("covtrack: ")] == [
            "covtrack: warning: supervisor-0 started without --secret-file: its frames carry no "
            "MAC and it takes frames from anybody who reaches the router, in any process's name",
            "covtrack: run interrupted after its last step (every step is written); plots not "
            f"drawn: covtrack plot {out}"], log
    finally:
        for p in (sup, *procs):
            if p.poll() is None:
                p.kill()
                p.wait()
