"""Loss of the router, pauses of the router and of the supervisor — real processes.

A router killed with SIGKILL (as the OOM killer does) is seen by the launcher's waitpid and
named ("router crashed: killed by SIGKILL") within seconds, and no robot is respawned against
it.  A pause (SIGSTOP, then SIGCONT 5 s later: Ctrl-Z then ``fg``) of the router or of the
supervisor is an outage, not a crash: the run goes on and equals the centralised run
(docs/faults.md, "Pauses and the loss of the router or the supervisor").
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from contextlib import ExitStack
from pathlib import Path

import pytest

import covtrack.supervisor.run.distributed as distributed
from covtrack.common.protocol.actions import Advance, Forget, Respawn, Wait
from covtrack.common.protocol.link import round_of
from covtrack.common.scenario.schema import load
from covtrack.runtime.lifetime import exit_text, interruptible, quiet_interrupts
from covtrack.runtime.router import free_port
from covtrack.supervisor.output.compare import compare_runs
from covtrack.supervisor.output.rundir import read_steps
from covtrack.supervisor.run.central import run_centralized
from covtrack.supervisor.run.launch import run_distributed
from tests.support.hooks import during_steps
from tests.support.procs import ProcessWatch
from tests.test_barrier import AGENTS, TARGETS, barrier, ready, target_pos

pytestmark = pytest.mark.integration
ROOT = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-m", "covtrack"]
PAUSE_S = 5.0


def _base(steps: int):
    return load("scenarios/base.toml", [f"run.steps={steps}"])


def _equals_central(sc, run: Path, tmp_path: Path) -> None:
    run_centralized(sc, tmp_path / "central", rerun="off", progress=False)
    assert compare_runs(run, tmp_path / "central") == []


def _router_pid(fleet) -> int:
    return fleet.children["router"].proc.pid


@pytest.fixture
def at_step():
    """``at_step(k, act)``: ``act(launch)`` runs once, when StepStart(k) is out."""
    acted: list[float] = []
    with ExitStack() as hooks:
        def install(k: int, act) -> list[float]:
            def once(step: int, run) -> None:
                if step == k and not acted:
                    act(run)
                    acted.append(time.monotonic())

            hooks.enter_context(during_steps(once))
            return acted

        yield install


def test_a_router_killed_mid_run_is_named_at_once_and_nothing_is_respawned(
        tmp_path, at_step, monkeypatch):
    acted = at_step(4, lambda ln: os.kill(_router_pid(ln.fleet), signal.SIGKILL))
    stopped: list[float] = []
    real_stop = distributed.Supervisor.stop

    def stop(self, reason, step):
        stopped.append(time.monotonic())
        real_stop(self, reason, step)

    monkeypatch.setattr(distributed.Supervisor, "stop", stop)
    run_id = "rkill" + str(free_port())
    with ProcessWatch() as procs:
        summary = run_distributed(_base(30), tmp_path / "d", run_id, rerun="off",
                                  progress=False)
    assert summary["outcome"] == "aborted"
    assert summary["error"].startswith("router crashed: killed by SIGKILL (log "), summary
    assert summary["stopped_at_step"] in (4, 5)  # the step under way when the router died
    detection = stopped[0] - acted[0]
    assert 0 <= detection < 10.0, detection  # the router's exit, not a step timeout (60 s)
    assert summary["processes"] == 19  # router, 6 agents, 12 targets: nobody respawned
    assert len(procs.started_with("agent", run_id)) == 6
    procs.assert_none_alive(grace_s=10)
    faults = summary["faults"]  # the crash is the router's: the robots seen gone are not lost
    assert (faults["lost"], faults["respawned"], faults["dropped"]) == ([], [], [])
    (crash,) = faults["outages"]
    assert crash["cause"] == "router crashed" and crash["error"] == summary["error"]
    assert crash["step"] == summary["stopped_at_step"] and crash["duration_s"] is None
    assert 0 < crash["since_start_s"] < summary["total_wall_s"]
    assert 0 <= crash["seen_gone"] <= 18 and crash["redone_step"] is None


@pytest.mark.slow
def test_a_router_paused_for_five_seconds_is_waited_for(tmp_path, at_step):
    def pause(ln) -> None:
        pid = _router_pid(ln.fleet)
        os.kill(pid, signal.SIGSTOP)
        threading.Timer(PAUSE_S, os.kill, (pid, signal.SIGCONT)).start()

    acted = at_step(4, pause)
    sc = _base(12)
    with ProcessWatch() as procs:
        summary = run_distributed(sc, tmp_path / "d", "rpause" + str(free_port()),
                                  rerun="off", progress=False)
    assert acted and summary["outcome"] == "completed", summary["error"]
    assert summary["processes"] == 19 and summary["faults"]["lost"] == []
    assert summary["faults"]["redone_steps"] >= 1  # the step the outage cut was redone
    assert summary["faults"]["outages"] and summary["faults"]["respawned"] == []
    procs.assert_none_alive(grace_s=10)
    _equals_central(sc, tmp_path / "d", tmp_path)


@pytest.mark.slow
def test_a_router_this_run_did_not_start_is_waited_for_then_the_run_aborts(tmp_path, at_step):
    """No waitpid can see another's router die: its loss is an outage of OUTAGE_S (10 s)."""
    ep = f"tcp/127.0.0.1:{free_port()}"
    router = subprocess.Popen([*CLI, "router", "-l", ep], cwd=ROOT,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    acted = at_step(3, lambda ln: router.kill())
    try:
        summary = run_distributed(_base(30), tmp_path / "d", "xkill" + str(free_port()),
                                  connect=ep, rerun="off", progress=False)
    finally:
        router.kill()
        router.wait()
    assert acted and summary["outcome"] == "aborted"
    assert summary["error"] == "lost the router: no connection to it for 10 s"
    assert summary["processes"] == 18 and summary["faults"]["lost"] == []
    (outage,) = summary["faults"]["outages"]
    assert outage["cause"] == "connection lost" and outage["step"] == 3
    assert outage["redone_step"] is None and outage["duration_s"] >= 10.0  # never back


def _recorded(run: Path) -> int:
    return len(read_steps(run)) if (run / "steps.jsonl").exists() else 0


@pytest.mark.slow
def test_a_supervisor_paused_for_five_seconds_goes_on(tmp_path):
    sc, run_id = _base(20), "spause" + str(free_port())
    run = tmp_path / run_id
    cmd = [*CLI, "run", "scenarios/base.toml", "--set", "run.steps=20", "--out", str(tmp_path),
           "--run-id", run_id, "--rerun", "off", "--no-progress"]
    with ProcessWatch() as procs:
        p = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                             text=True, start_new_session=True)
        try:
            deadline = time.monotonic() + 90
            while _recorded(run) < 4 and time.monotonic() < deadline and p.poll() is None:
                time.sleep(0.02)
            p.send_signal(signal.SIGSTOP)
            time.sleep(PAUSE_S)
            p.send_signal(signal.SIGCONT)
            _, err = p.communicate(timeout=120)
        finally:
            procs.kill_survivors()
    summary = json.loads((run / "summary.json").read_text())
    assert (p.returncode, summary["outcome"]) == (0, "completed"), err
    assert summary["processes"] == 19
    assert len(procs.started_with("agent", run_id)) == 6  # nobody respawned
    faults = summary["faults"]  # every token vanished with its session: an outage, not losses
    assert (faults["lost"], faults["respawned"]) == ([], [])
    (outage,) = faults["outages"]
    assert outage["cause"] == "supervisor stalled" and outage["seen_gone"] == 18
    assert PAUSE_S <= outage["duration_s"] < PAUSE_S + 5 and outage["redone_step"] == outage[
        "step"] and faults["redone_steps"] >= 1
    assert 4 <= outage["step"] <= 6 and 0 < outage["since_start_s"] < summary["total_wall_s"]
    step = outage["step"]
    assert (f"covtrack: step {step}: lost the connection to the router (supervisor stalled); "
            "waiting for it") in err.splitlines()
    assert f"covtrack: step {step}: the router is back after " in err
    assert "lost\n" not in err and "respawned" not in err
    _equals_central(sc, run, tmp_path)


# -- the pure parts: the barrier forgives an outage, the lifetime helpers ---------------------


def test_an_outage_blames_and_respawns_nobody_and_redoes_the_step():
    bar = barrier()
    ready(bar)
    target_pos(bar, round_of(0, 0), 0)
    bar.on_lost(("agent", 0), at=1.0)  # every token vanishes with the router's connection
    for who in AGENTS[1:] + TARGETS:
        assert bar.on_lost(who, at=1.1) == []
    for who in AGENTS + TARGETS[:1]:
        bar.on_alive(who)  # the sessions reconnect
    assert bar.on_outage_over() == [Wait(60.0)]  # target 1 is not back yet
    assert bar.events.lost == [] and bar.events.dropped == []
    out = bar.on_alive(TARGETS[1])
    assert out[0] == Advance(round_of(0, 1))  # the step redone at its next attempt
    assert not any(isinstance(a, Respawn | Forget) for a in out)


def test_a_loss_that_is_back_before_the_recovery_is_not_replaced():
    bar = barrier()
    ready(bar)
    bar.on_lost(("agent", 0), at=1.0)
    bar.on_lost(("agent", 2), at=1.0)
    bar.on_alive(("agent", 0))  # its session reconnected within the gathering
    assert bar.on_timeout(at=2.0) == [Forget(("agent", 2)),
                                      Respawn(("agent", 2), (6.0, 0.0), 0.0), Wait(60.0)]
    assert [e["process"] for e in bar.events.lost] == ["agent:0", "agent:2"]  # told, still


def test_an_outage_over_outside_a_gathering_does_nothing():
    bar = barrier()
    ready(bar)
    assert bar.on_outage_over() == []


def test_exit_text_names_the_signal():
    assert exit_text(-9) == "killed by SIGKILL"
    assert exit_text(-15) == "killed by SIGTERM"
    assert exit_text(0) == "exited with status 0"
    assert exit_text(3) == "exited with status 3"


class Blocking:
    """A context manager whose enter blocks (as zenoh.open waiting for its router)."""

    def __init__(self, seconds: float, until: threading.Event | None = None):
        self.seconds, self.until = seconds, until  # blocks ``seconds``, or until ``until`` is set
        self.entered, self.exited = False, threading.Event()

    def __enter__(self):
        if self.until is None:
            time.sleep(self.seconds)
        else:
            self.until.wait(self.seconds)
        self.entered = True
        return self

    def __exit__(self, *exc):
        self.exited.set()


def test_interruptible_gives_the_value_and_exits_the_context():
    cm = Blocking(0.05)
    with interruptible(cm) as value:
        assert value is cm and cm.entered and not cm.exited.is_set()
    assert cm.exited.is_set()


def test_an_interrupt_during_a_blocking_enter_is_raised_and_the_late_context_is_exited():
    release = threading.Event()  # the enter blocks until the interrupt has been raised
    cm = Blocking(30.0, until=release)
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        threading.Timer(0.1, os.kill, (os.getpid(), signal.SIGINT)).start()
        with pytest.raises(KeyboardInterrupt), interruptible(cm):
            pytest.fail("the body must not run")
        assert not cm.entered  # raised while the enter still blocked
    finally:
        release.set()
        signal.signal(signal.SIGINT, old)
    assert cm.exited.wait(5.0)  # the helper thread exits it once it is entered


def test_quiet_interrupts_call_hurry_instead_of_raising():
    hurried = []
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        restore = quiet_interrupts(lambda: hurried.append(1))
        os.kill(os.getpid(), signal.SIGINT)
        os.kill(os.getpid(), signal.SIGTERM)
        signal.getsignal(signal.SIGINT)  # a bytecode boundary: the handlers have run
        restore()
        assert hurried == [1, 1]
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    finally:
        signal.signal(signal.SIGINT, old)


def test_the_fault_record_tells_an_outage_of_its_own_connection_from_lost_processes():
    from covtrack.common.protocol.barrier import Events
    from covtrack.supervisor.run.fault_record import FaultRecord

    rec = FaultRecord(Events(), started=1000.0, lease_s=1.0)
    rec.stalled(10.0, 15.0)  # this process did not run for 5 s: its session was dropped
    rec.gathering(15.01)
    assert rec.own_link_dropped(all_gone=True)
    assert not rec.own_link_dropped(all_gone=False)  # Zenoh ran on: one process's own loss
    rec.stalled(20.0, 20.5)  # shorter than the lease: not a loss of the session
    rec.gathering(40.0)  # long after the 5 s stall
    assert not rec.own_link_dropped(all_gone=True)
    rec.link_down(40.2)  # seen without its router during the gathering
    assert rec.own_link_dropped(all_gone=False)
    rec.gathering(60.0)
    rec.stalled(59.0, 64.0)
    begun = rec.outage_began(7, 64.6, seen_gone=18)
    assert begun == 59.0 and rec.outage_over(65.0, redone=True) == 6.0
    (outage,) = rec.events.outages
    assert (outage["cause"], outage["step"], outage["duration_s"], outage["redone_step"],
            outage["seen_gone"]) == ("supervisor stalled", 7, 6.0, 7, 18)
    rec.events.lost.append({"process": "agent:2", "time": 1002.5})
    rec.report(3)
    assert rec.events.lost == [{"process": "agent:2", "time": 1002.5, "step": 3,
                                "since_start_s": 2.5}]
