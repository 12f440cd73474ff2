"""Several hosts, emulated with Linux network namespaces: router, supervisor and robots apart.

Topology (made per test, names unique per run, nothing added to the host's namespace)::

    ns SUP  sup0 10.213.1.2/24 ── veth ── r-sup 10.213.1.1/24  ns ROUTER  (covtrack router,
    ns ROB  rob0 10.213.2.2/24 ── veth ── r-rob 10.213.2.1/24              tcp/0.0.0.0:7447)

There is no route between SUP and ROB and no forwarding: every message goes through the router,
as with a router host and robot hosts on a lab network. Processes are started with
``ip netns exec NS python -m covtrack ...`` exactly as on separate hosts (``-e
tcp/ROUTER:7447``). Every process is killed by its pid and every namespace deleted (which
deletes its veth ends) in the fixture's ``finally``, also when a test fails.
Needs root and ``ip netns``; skipped with the reason otherwise.
"""

from __future__ import annotations

import json
import os
import re
import secrets
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from covtrack.supervisor.output.compare import compare_runs
from covtrack.supervisor.run.central import run_centralized
from tests.support.split import base_scenario, steps_written

pytestmark = pytest.mark.integration
ROOT = Path(__file__).resolve().parents[1]
PORT = 7447
ROUTER_SUP, SUP = "10.213.1.1", "10.213.1.2"
ROUTER_ROB, ROB = "10.213.2.1", "10.213.2.2"


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    return subprocess.run(["ip", *args], capture_output=True, text=True, timeout=20,
                          check=check)


@dataclass
class Lab:
    """Three namespaces and the processes started in them."""

    tag: str
    logs: Path
    made: list[str] = field(default_factory=list)
    procs: dict[str, subprocess.Popen] = field(default_factory=dict)

    @property
    def router(self) -> str:
        return f"ct{self.tag}-rt"

    @property
    def sup(self) -> str:
        return f"ct{self.tag}-sup"

    @property
    def rob(self) -> str:
        return f"ct{self.tag}-rob"

    def build(self) -> None:
        for ns in (self.router, self.sup, self.rob):
            _ip("netns", "add", ns)
            self.made.append(ns)
            _ip("-n", ns, "link", "set", "lo", "up")
        for here, there, ns, addr_r, addr in (("r-sup", "sup0", self.sup, ROUTER_SUP, SUP),
                                              ("r-rob", "rob0", self.rob, ROUTER_ROB, ROB)):
            _ip("link", "add", here, "netns", self.router, "type", "veth",
                "peer", "name", there, "netns", ns)
            _ip("-n", self.router, "addr", "add", f"{addr_r}/24", "dev", here)
            _ip("-n", ns, "addr", "add", f"{addr}/24", "dev", there)
            _ip("-n", self.router, "link", "set", here, "up")
            _ip("-n", ns, "link", "set", there, "up")

    def spawn(self, ns: str, name: str, *args: str) -> subprocess.Popen:
        argv = ["ip", "netns", "exec", ns, sys.executable, "-m", "covtrack", *args]
        with open(self.logs / f"{name}.log", "wb") as log:
            proc = subprocess.Popen(argv, cwd=ROOT, stdout=log, stderr=subprocess.STDOUT,
                                    stdin=subprocess.DEVNULL, start_new_session=True)
        self.procs[name] = proc
        return proc

    def log(self, name: str) -> str:
        path = self.logs / f"{name}.log"
        return path.read_text(errors="replace")[-3000:] if path.exists() else ""

    def cleanup(self, grace_s: float = 5.0) -> None:
        for proc in self.procs.values():
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGTERM)
        deadline = time.monotonic() + grace_s
        for proc in self.procs.values():
            try:
                proc.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
        for ns in reversed(self.made):
            _ip("netns", "del", ns, check=False)  # deletes the veth ends inside it too


def _why_not() -> str | None:
    if os.geteuid() != 0:
        return "network namespaces need root"
    if shutil.which("ip") is None:
        return "iproute2 (ip) is not installed"
    probe = f"ctprobe{os.getpid()}"
    made = _ip("netns", "add", probe, check=False)
    if made.returncode != 0:
        return f"ip netns unavailable: {made.stderr.strip()}"
    _ip("netns", "del", probe, check=False)
    return None


@pytest.fixture
def lab(tmp_path):
    reason = _why_not()
    if reason:
        pytest.skip(reason)
    logs = tmp_path / "logs"
    logs.mkdir()
    lab = Lab(f"{os.getpid() % 100000}{secrets.token_hex(2)}", logs)
    try:
        lab.build()
        yield lab
    finally:
        lab.cleanup()
        left = _ip("netns", "list").stdout
        assert not re.search(rf"ct{lab.tag}-", left), f"namespaces left behind: {left}"


def _start(lab: Lab, sc, scenario: Path, runs: Path, run_id: str) -> subprocess.Popen:
    """Router, then robots, then the supervisor, each in its own namespace."""
    lab.spawn(lab.router, "router", "router", "-l", f"tcp/0.0.0.0:{PORT}")
    robots = [("agent", i) for i in range(sc.n_agents)]
    robots += [("target", t) for t in range(sc.n_targets)]
    for kind, i in robots:
        lab.spawn(lab.rob, f"{kind}-{i}", kind, "--run-id", run_id, "--id", str(i),
                  "--scenario", str(scenario), "-e", f"tcp/{ROUTER_ROB}:{PORT}",
                  "--connect-timeout-ms", "30000")
    return lab.spawn(lab.sup, "supervisor", "supervisor", str(scenario), "--run-id", run_id,
                     "--out", str(runs), "-e", f"tcp/{ROUTER_SUP}:{PORT}", "--rerun", "off",
                     "--no-progress", "--process-timeout", str(PROCESS_TIMEOUT_S))


def test_router_supervisor_and_robots_in_separate_namespaces_equal_centralised(lab, tmp_path):
    # The supervisor's namespace cannot reach the robots': only the router joins them.
    unreachable = _ip("-n", lab.sup, "route", "get", ROB, check=False)
    assert unreachable.returncode != 0 and "unreachable" in unreachable.stderr
    sc, scenario = base_scenario(tmp_path, 10)
    runs = tmp_path / "runs"
    sup = _start(lab, sc, scenario, runs, "netns")
    try:
        assert sup.wait(timeout=60) == 0, lab.log("supervisor")
    except subprocess.TimeoutExpired:
        pytest.fail(f"supervisor still running after 60 s:\n{lab.log('supervisor')}")
    summary = json.loads((runs / "netns" / "summary.json").read_text())
    assert (summary["outcome"], summary["steps_completed"]) == ("completed", 10)
    cent = tmp_path / "cent"
    run_centralized(sc, cent, rerun="off", progress=False)
    assert compare_runs(runs / "netns", cent) == []


PROCESS_TIMEOUT_S = 5  # how long the supervisor waits for a lost robot to come back


def test_partition_mid_run_aborts_the_run_naming_a_lost_process(lab, tmp_path):
    """``covtrack supervisor`` with the default crash policy (``respawn``), which awaits a lost
    robot (a restart policy or a reconnection brings it back; ``supervisor.run.rejoin``):

    - the robots' host is cut off mid-run (its link goes down; no RST, no FIN);
    - the router expires the robots' sessions after their Zenoh lease (``faults.lease_ms``),
      their liveliness tokens vanish, the supervisor names them and waits ``--process-timeout``
      (5 s here) for them, then aborts the run (exit status 1) naming the processes still
      missing, keeping every step completed before the cut;
    - the cut-off robots stop by themselves ("supervisor-gone", exit status 3, which a restart
      policy restarts) once their own session to the router expires: no orphan is left.
    (docs/deployment.md, "When a host drops out"; tests/test_docker.py brings them back.)
    """
    sc, scenario = base_scenario(tmp_path, 400)  # far more steps than happen before the cut
    runs = tmp_path / "runs"
    steps = runs / "part" / "steps.jsonl"
    sup = _start(lab, sc, scenario, runs, "part")
    deadline = time.monotonic() + 60
    while steps_written(steps) < 3:
        assert sup.poll() is None, lab.log("supervisor")
        assert time.monotonic() < deadline, f"no 3 steps in 60 s:\n{lab.log('supervisor')}"
        time.sleep(0.05)
    _ip("-n", lab.rob, "link", "set", "rob0", "down")
    cut = time.monotonic()
    try:
        code = sup.wait(timeout=90)
    except subprocess.TimeoutExpired:
        pytest.fail(f"supervisor did not give up 90 s after the cut:\n{lab.log('supervisor')}")
    waited = time.monotonic() - cut
    summary = json.loads((runs / "part" / "summary.json").read_text())
    assert code == 1 and summary["outcome"] == "aborted", lab.log("supervisor")
    missing = re.search(r"waiting for processes: (agent|target) \[(\d+)", summary["error"])
    assert missing, summary["error"]
    n = sc.n_agents if missing[1] == "agent" else sc.n_targets
    assert 0 <= int(missing[2]) < n
    assert re.search(r"lost at step \d+; waiting up to 5 s for it to come back",
                     lab.log("supervisor"))
    assert "covtrack: error: run aborted" in lab.log("supervisor")
    assert 3 <= summary["steps_completed"] == steps_written(steps) < sc.run.steps
    assert waited < 60, f"the supervisor took {waited:.1f} s after the cut"  # seen: 17-34 s
    for name, proc in lab.procs.items():
        if name not in ("router", "supervisor"):
            left = max(0.0, 25 + PROCESS_TIMEOUT_S - (time.monotonic() - cut))
            try:
                assert proc.wait(timeout=left) == 3, lab.log(name)  # supervisor-gone
            except subprocess.TimeoutExpired:
                pytest.fail(f"{name} still running 25 s after the cut:\n{lab.log(name)}")
            if name.startswith("agent"):  # targets print nothing when they stop
                assert "supervisor-gone" in lab.log(name)
