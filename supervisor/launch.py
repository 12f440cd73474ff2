"""``covtrack run SCENARIO``: start a router, one process per agent and per target, supervise.

Processes are started with ``subprocess`` (never fork: a forked child cannot open a Zenoh
session).  Every child is a Zenoh client of one router; the router is a Python session started
here unless ``--connect`` names one.  Children's output goes to ``RUN_DIR/logs/``.  Whatever
happens — success, a failure, Ctrl-C — every child is terminated (SIGTERM, then SIGKILL) before
this returns, so no orphan process is left.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from common.lloyd import Params
from common.scenario import Scenario
from supervisor.bus import Bus, client_config, open_session
from supervisor.distributed import RunAborted, Supervisor, Timeouts
from supervisor.progress import Progress
from supervisor.recorder import Recorder
from supervisor.router import free_port

PY = [sys.executable, "-m", "supervisor.cli"]


@dataclass
class Child:
    name: str
    proc: subprocess.Popen
    log: Path


@dataclass
class Fleet:
    """The child processes of one run."""

    logs: Path
    children: list[Child] = field(default_factory=list)

    def spawn(self, name: str, argv: list[str]) -> Child:
        log = self.logs / f"{name}.log"
        with open(log, "wb") as out:
            proc = subprocess.Popen(argv, stdout=out, stderr=subprocess.STDOUT,
                                    stdin=subprocess.DEVNULL, start_new_session=True)
        child = Child(name, proc, log)
        self.children.append(child)
        return child

    def check(self) -> None:
        """Raise RunAborted if a child exited before the run ended (naming it and its log)."""
        for c in self.children:
            code = c.proc.poll()
            if code is not None:
                tail = _tail(c.log)
                raise RunAborted(f"{c.name} exited with status {code} (log {c.log}): {tail}")

    def shutdown(self, grace_s: float = 5.0) -> None:
        for c in self.children:
            if c.proc.poll() is None:
                _signal(c.proc, signal.SIGTERM)
        deadline = time.monotonic() + grace_s
        for c in self.children:
            try:
                c.proc.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                _signal(c.proc, signal.SIGKILL)
                c.proc.wait()


def _signal(proc: subprocess.Popen, sig: int) -> None:
    try:
        os.killpg(proc.pid, sig)
    except ProcessLookupError:
        pass


def _tail(path: Path, lines: int = 3) -> str:
    try:
        text = path.read_text(errors="replace").strip().splitlines()
    except OSError:
        return ""
    return " | ".join(text[-lines:])


def child_argv(kind: str, run_id: str, pid: int, scenario: Path, connect: str) -> list[str]:
    return [*PY, kind, "--run-id", run_id, "--id", str(pid), "--scenario", str(scenario),
            "--connect", connect]


def run_distributed(sc: Scenario, out: Path, run_id: str, *, connect: str | None = None,
                    rerun: str = "file", rerun_url: str | None = None, progress: bool = True,
                    timeouts: Timeouts | None = None) -> dict:
    """Run ``sc`` as real processes; write the run directory ``out``; return the summary."""
    params = Params.from_scenario(sc)
    rec = Recorder(out, sc, params, "distributed", rerun=rerun, rerun_url=rerun_url)
    fleet = Fleet(out / "logs")
    fleet.logs.mkdir(exist_ok=True)
    outcome, error, startup = "completed", None, None
    t0 = time.perf_counter()
    try:
        if connect is None:
            connect = f"tcp/127.0.0.1:{free_port()}"
            fleet.spawn("router", [*PY, "router", "--listen", connect])
        scenario = out / "scenario.toml"
        for i in range(sc.n_agents):
            fleet.spawn(f"agent-{i}", child_argv("agent", run_id, i, scenario, connect))
        for t in range(sc.n_targets):
            fleet.spawn(f"target-{t}", child_argv("target", run_id, t, scenario, connect))
        startup, error = supervise(sc, params, rec, run_id, connect, fleet.check, timeouts,
                                   progress, t0)
        if error is not None:
            outcome = "failed"
    except KeyboardInterrupt:
        outcome, error = "interrupted", "interrupted by the user"
    finally:
        fleet.shutdown()
        extra = {"run_id": run_id, "error": error, "processes": len(fleet.children),
                 "startup_s": startup, "total_wall_s": time.perf_counter() - t0}
        summary = rec.finish(outcome, extra)
    return summary


def supervise(sc, params, rec, run_id, connect, watchdog=None, timeouts=None, progress=True,
              t0=None):
    """Open the supervisor's session and run every step; returns (startup seconds, error).

    ``covtrack supervisor`` (docker compose, several hosts) calls this too, without a fleet.
    """
    t0 = time.perf_counter() if t0 is None else t0
    cfg = client_config([connect], timeout_ms=15_000)
    with open_session(cfg) as session, Bus(session, run_id, n_agents=sc.n_agents,
                                           n_targets=sc.n_targets) as bus:
        sup = Supervisor(bus, sc, params, rec, timeouts=timeouts, watchdog=watchdog)
        sup.open()
        bar = Progress(sc.run.steps, "steps", enabled=progress)
        step = 0
        try:
            sup.wait_ready()
            startup = time.perf_counter() - t0
            for step in range(sc.run.steps):
                sup.step(step)
                bar.update()
            sup.stop("completed", step)
            return startup, None
        except RunAborted as exc:
            sup.stop(f"aborted: {exc}", step)
            return time.perf_counter() - t0, str(exc)
        except KeyboardInterrupt:
            sup.stop("interrupted", step)
            raise
