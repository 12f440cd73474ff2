"""``covtrack run SCENARIO``: start a router, one process per agent and per target, supervise.

Processes are started with ``subprocess`` (never fork: a forked child cannot open a Zenoh
session).  Every child is a Zenoh client of one router; the router is a Python session started
here unless ``--connect`` names one.  Children's output goes to ``RUN_DIR/logs/``.  Whatever
happens — success, a failure, Ctrl-C — every child is terminated (SIGTERM, then SIGKILL) before
this returns; and children exit by themselves if this process dies (they watch its pid and the
supervisor's liveliness token), so no orphan process is left.

A run is closed by default (``runtime.access``): every process gets its own Zenoh user and
password through an inherited pipe, and the router admits those users only, each with the keys of
its own name; ``open_run`` (``--open``) turns this off, ``secret_file`` derives the passwords
from a secret (a router started elsewhere with the same secret, docker compose, several hosts).

Fault injection of processes (``[faults]``): ``kill = ["agent:3@step:10"]`` SIGKILLs a process
during that step; ``chaos_kill_prob`` kills a random agent during a step, drawn from
``faults.seed``.  The supervisor's crash policy then respawns it or drops it.
"""

from __future__ import annotations

import contextlib
import os
import random
import re
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import zenoh

from covtrack.common.control.lloyd import Params
from covtrack.common.defaults import CONNECT_TIMEOUT_MS, LEASE_MS, LOCAL_ENDPOINT
from covtrack.common.protocol.faults import FAULT_NAMES
from covtrack.common.protocol.link import parse_kill
from covtrack.common.protocol.topics import check_run_id
from covtrack.common.scenario.schema import Scenario
from covtrack.common.types import SUPERVISOR
from covtrack.runtime.access import Admission, Credentials, admission, client_auth
from covtrack.runtime.lifetime import exit_text, interruptible, quiet_interrupts
from covtrack.runtime.lowlatency import cpu_latency_request
from covtrack.runtime.router import free_port
from covtrack.runtime.session import apply_zenoh_config_file, client_config
from covtrack.runtime.transport import open_transport
from covtrack.supervisor.output.progress import Progress
from covtrack.supervisor.output.recorder import Recorder, describe, run_outcome
from covtrack.supervisor.output.rundir import RunLock
from covtrack.supervisor.run.distributed import (
    Hooks,
    RouterCrashed,
    RunAborted,
    Supervisor,
)
from covtrack.supervisor.run.fleet import Child, Fleet  # noqa: F401  (Child: re-exported)
from covtrack.supervisor.run.options import RunOptions
from covtrack.supervisor.run.whole import interrupts_noted, kill_all, preload, spawn

PY = [sys.executable, "-m", "covtrack"]


def child_argv(kind: str, run_id: str, pid: int, scenario: Path, connect: str,
               lease_ms: int = LEASE_MS, zenoh_config_file: str | None = None) -> list[str]:
    argv = [*PY, kind, "--run-id", run_id, "--id", str(pid), "--scenario", str(scenario),
            "--connect", connect, "--lease-ms", str(lease_ms), "--parent", str(os.getpid())]
    return argv + ([f"--zenoh-config={zenoh_config_file}"] if zenoh_config_file else [])


@dataclass
class Launch:
    """Everything needed to (re)start the processes of one run."""

    sc: Scenario
    run_id: str
    scenario: Path
    connect: str
    fleet: Fleet
    zenoh_config_file: str | None = None
    admission: Admission = Admission("open")

    def spawn(self, kind: str, pid: int) -> None:
        """A process for ``who`` as the scenario starts it; an agent's first StepStart tells it
        where it stands (``StepStart.pose``), so a respawned or resumed one needs no more."""
        argv = child_argv(kind, self.run_id, pid, self.scenario, self.connect,
                          self.sc.faults.lease_ms, self.zenoh_config_file)
        cred = self.admission.credentials((kind, pid))
        spawn(self.fleet, f"{kind}-{pid}", argv, None if cred is None else cred.to_json())

    def respawn(self, who, start, heading) -> None:
        self.fleet.kill(f"{who[0]}-{who[1]}")  # a hung process is still there
        self.spawn(who[0], who[1])

    def hooks(self) -> Hooks:
        kills: dict[int, list] = {}
        for item in self.sc.faults.kill:
            who, step = parse_kill(item)
            kills.setdefault(step, []).append(who)
        rng = random.Random(f"chaos/{self.sc.faults.seed}")
        done: set[int] = set()

        def during_step(k: int) -> None:
            if k in done:
                return  # a redone step is not killed again
            done.add(k)
            victims = list(kills.get(k, []))
            if rng.random() < self.sc.faults.chaos_kill_prob:
                victims.append(("agent", rng.randrange(self.sc.n_agents)))
            for who in victims:
                self.fleet.kill(f"{who[0]}-{who[1]}")

        return Hooks(watchdog=self.watchdog, respawn=self.respawn, during_step=during_step)

    def watchdog(self) -> None:
        """RunAborted if the run's router exited (any exit: a router never ends by itself
        during a run; a signal is a crash, named), or a child exited on its own."""
        router = self.fleet.children.get("router")
        code = None if router is None else router.proc.poll()
        if code is not None:
            raise RouterCrashed(f"router crashed: {exit_text(code)} (log {router.log})")
        self.fleet.check()


def run_distributed(sc: Scenario, out: Path, run_id: str, options: RunOptions | None = None, *,
                    resume_from=None, lock: RunLock | None = None, **fields) -> dict:
    """Run ``sc`` as real processes; write the run directory ``out``; return the summary.

    ``options`` (``supervisor.run.options.RunOptions``; ``fields``: any of its fields given as
    keywords, replacing the object's): the recording, the progress bar, the router, timeouts,
    Zenoh config, low latency and access.  ``low_latency``: hold a PM QoS CPU latency request
    for the run (``runtime.lowlatency``): True (LowLatencyUnavailable before anything is written
    if it cannot be made), False, or ``"auto"`` (if it can be made); ``summary["low_latency"]``
    says whether it was held.  ``open_run``: admit anybody (a warning line); ``secret_file``:
    the passwords derived from that secret (``runtime.access.admission``; ``summary["access"]``
    says which).  ``ros2``: mirror every step on ROS 2 (``supervisor.ros2.mirror``), up before
    the robots.  ``resume_from`` = (first step, positions, headings) continues a run (``lock``:
    taken by it).

    A bad run id, endpoint or Zenoh config file: ValueError before anything is written.  Then
    every end is in summary.json: completed, aborted (the barrier gave up), failed (an exception,
    e.g. no router) or interrupted (then RunInterrupted is raised).
    """
    opts = RunOptions.of(options, **fields)
    check_run_id(run_id)
    session_config(sc, opts.connect or LOCAL_ENDPOINT, opts.connect_timeout_ms,
                   opts.zenoh_config_file)
    adm = admission(run_id, sc.n_agents, sc.n_targets, local_router=opts.connect is None,
                    open_run=opts.open_run, secret_file=opts.secret_file,
                    zenoh_config_file=opts.zenoh_config_file)
    with cpu_latency_request(opts.low_latency) as held:
        return _run_distributed(sc, out, run_id, opts, adm, resume_from=resume_from, lock=lock,
                                low_latency=held)


def _run_distributed(sc: Scenario, out: Path, run_id: str, opts: RunOptions, adm: Admission, *,
                     resume_from, lock: RunLock | None, low_latency: bool) -> dict:
    params = Params.from_scenario(sc)
    preload(opts.rerun)
    with interrupts_noted() as noted:  # a run directory, then its summary
        rec = Recorder(out, sc, params, "distributed", rerun=opts.rerun,
                       rerun_url=opts.rerun_url, resume=resume_from is not None, lock=lock,
                       plots=opts.plots)
    fleet = Fleet(out / "logs")
    late = LateInterrupts(lambda: kill_all(fleet))
    first, positions, headings = (resume_from or (0, None, None))[:3]
    startup = events = None
    t0 = time.perf_counter()
    with run_outcome() as end:
        try:
            if noted:
                raise KeyboardInterrupt
            fleet.logs.mkdir(exist_ok=True)
            _mirror(rec, sc, opts.ros2)
            launch = _launch(sc, run_id, out, fleet, opts, positions=positions, adm=adm)
            startup, error, events = supervise(
                sc, params, rec, run_id, launch.connect, opts, hooks=launch.hooks(), t0=t0,
                first_step=first, positions=positions, headings=headings,
                credentials=adm.credentials(SUPERVISOR))
            if error is not None:
                end.abort(error)
        finally:  # a further Ctrl-C kills the children at once, and the summary is written
            restore = quiet_interrupts(late.hurry)
            hurry = isinstance(sys.exc_info()[1], KeyboardInterrupt)
            fleet.shutdown(grace_s=1.0 if hurry else 5.0)
    extra = {"run_id": run_id, "startup_s": startup,
             "processes": len(fleet.children) + len(fleet.retired),
             "total_wall_s": time.perf_counter() - t0, "low_latency": low_latency,
             "access": adm.mode,
             "faults": fault_summary(sc, events)}
    try:
        late.down = True  # from now on a Ctrl-C stops what is left (plots): the data are whole
        summary = rec.finish(end.outcome, extra, error=end.error, interrupted=bool(late.noted))
    finally:
        restore()
    end.interrupted(summary, out)
    return summary


def _mirror(rec: Recorder, sc: Scenario, ros2: bool) -> None:
    """With ``ros2``: the mirror's participant and writers, created before any robot exists."""
    if ros2:
        from covtrack.supervisor.ros2.mirror import attach

        attach(rec, sc)


class LateInterrupts:
    """The SIGINT / SIGTERM handler of a run shutting down: it notes the signal (the summary
    says ``interrupted``) and calls ``kill`` (the children go at once); once ``down`` (every
    child reaped, the summary is being written) it raises KeyboardInterrupt, which stops the
    work left (plots), not the summary."""

    def __init__(self, kill) -> None:
        self.kill, self.noted, self.down = kill, [], False

    def hurry(self) -> None:
        self.noted.append(1)
        self.kill()
        if self.down:
            raise KeyboardInterrupt


def _launch(sc: Scenario, run_id: str, out: Path, fleet: Fleet, opts: RunOptions, *, positions,
            adm: Admission) -> Launch:
    """Start the router (unless ``opts.connect`` names one), every agent and every target."""
    connect, zenoh_config_file = opts.connect, opts.zenoh_config_file
    if connect is None:
        connect = f"tcp/127.0.0.1:{free_port()}"
        extra_args = [f"--zenoh-config={zenoh_config_file}"] if zenoh_config_file else []
        spawn(fleet, "router", [*PY, "router", "--listen", connect,
                                "--parent", str(os.getpid()), *extra_args],
              None if adm.access is None else adm.access.to_json())
    launch = Launch(sc, run_id, out / "scenario.toml", connect, fleet, zenoh_config_file, adm)
    for i in range(sc.n_agents) if positions is None else sorted(positions):
        launch.spawn("agent", i)
    for t in range(sc.n_targets):
        launch.spawn("target", t)
    return launch


def session_config(sc: Scenario, connect: str, connect_timeout_ms: int = CONNECT_TIMEOUT_MS,
                   zenoh_config_file: str | None = None, credentials: Credentials | None = None):
    """The supervisor's Zenoh client config; ValueError (one line) for a bad endpoint or
    config file, so that a bad input is refused before anything is written."""
    try:
        cfg = client_config([connect], timeout_ms=connect_timeout_ms,
                            lease_ms=sc.faults.lease_ms)
        return client_auth(apply_zenoh_config_file(cfg, zenoh_config_file), credentials)
    except zenoh.ZError as exc:  # Zenoh's own message, without its Rust source locations
        found = re.search(r'msg: "(.*?)(?: at /[^"]*)?"', str(exc))
        text = found.group(1) if found else str(exc).split(" at /")[0]
        raise ValueError(f"--connect {connect!r}: {text}") from None
    except ValueError as exc:
        raise ValueError(str(exc).split(" at /")[0]) from None


def fault_summary(sc: Scenario, events) -> dict:
    f = sc.faults
    out = {**{name: getattr(f, name) for name in FAULT_NAMES}, "seed": f.seed, "policy": f.policy,
           "kill": list(f.kill), "chaos_kill_prob": f.chaos_kill_prob,
           "per_node": len(f.nodes), "per_link": len(f.links)}
    if events is not None:  # docs/outputs.md, docs/faults.md "The fault record"
        out |= {"lost": events.lost, "dropped": events.dropped,
                "redone_steps": events.redone_steps, "respawned": events.respawned,
                "outages": events.outages}
    return out


def supervise(sc, params, rec, run_id: str, connect: str, opts: RunOptions, *, hooks=None,
              t0=None, first_step: int = 0, positions=None, headings=None,
              credentials: Credentials | None = None):
    """Open the supervisor's session to the router ``connect`` and run the steps; returns
    (startup s, error, events).  ``opts``: the timeouts, progress bar, connect timeout and Zenoh
    config file.  ``covtrack supervisor`` (docker compose, several hosts) calls this too,
    without a fleet.
    """
    t0 = time.perf_counter() if t0 is None else t0
    cfg = session_config(sc, connect, opts.connect_timeout_ms, opts.zenoh_config_file,
                         credentials)
    keys = None if credentials is None else credentials.keys
    with interruptible(open_transport(cfg, run_id, ("supervisor", 0), sc, keys=keys)) as tr:
        sup = Supervisor(tr, sc, params, rec, timeouts=opts.timeouts, hooks=hooks,
                         positions=positions, headings=headings, first_step=first_step)
        bar = Progress(sc.run.steps - first_step, "steps", enabled=opts.progress)
        sup.faults.console = bar.note  # a fault's line, above the bar
        step = first_step
        try:
            sup.wait_ready()
            startup = time.perf_counter() - t0
            bar.ready(startup)  # its own line: the steps' times and ETA start now
            for step in range(first_step, sc.run.steps):
                sup.step(step)
                bar.update()
            sup.stop("completed", step)
            return startup, None, sup.events
        except RunAborted as exc:
            sup.stop(f"aborted: {exc}", step)
            return time.perf_counter() - t0, str(exc), sup.events
        except KeyboardInterrupt:
            _stop_quietly(sup, "interrupted", step)
            raise
        except Exception as exc:  # e.g. the disk full: the robots are told, then it goes on
            _stop_quietly(sup, f"failed: {describe(exc)}", step)
            raise
        finally:
            bar.end()  # an error message starts on a line of its own


def _stop_quietly(sup: Supervisor, reason: str, step: int) -> None:
    """Tell every process to stop, as far as one can while the run is failing."""
    with contextlib.suppress(Exception):
        sup.stop(reason, step)
