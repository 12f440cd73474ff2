"""How a local run starts its processes: the fork server (runtime/forkserver.py), the
switch back to new interpreters (``COVTRACK_LAUNCHER=spawn``) and the machine's process limits.

A forked robot must look, from outside, like the ``python -m covtrack agent ...`` it replaces: a
child of the supervisor in its own session, the same command line in ``/proc/PID/cmdline``,
stdin /dev/null, stdout and stderr its log, its credentials through ``--credentials-fd`` and
nowhere else, its exit status seen by the fleet.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from covtrack.runtime.access import Credentials
from covtrack.runtime.forkclient import Forked, ForkError
from covtrack.runtime.router import free_port
from covtrack.supervisor import preflight
from covtrack.supervisor.cli import main
from covtrack.supervisor.run.distributed import RunAborted
from covtrack.supervisor.run.fleet import Fleet
from tests.support.procs import ProcessWatch

ROOT = Path(__file__).resolve().parents[1]
BASE = str(ROOT / "scenarios" / "base.toml")
PY = [sys.executable, "-m", "covtrack"]
SECRET = "s3cret-password-of-the-agent"


def _agent(pid: int = 0, timeout_ms: int = 20_000) -> list[str]:
    """An agent that reads its credentials, then keeps trying a router nobody runs."""
    return [*PY, "agent", "--run-id", "t1", "--id", str(pid), "--scenario", BASE, "--connect",
            f"tcp/127.0.0.1:{free_port()}", "--connect-timeout-ms", str(timeout_ms),
            "--parent", str(os.getpid())]


def _proc(pid: int, name: str) -> str:
    return (Path("/proc") / str(pid) / name).read_bytes().decode(errors="replace")


def _stat(pid: int) -> list[str]:
    raw = _proc(pid, "stat")
    return raw[raw.rindex(")") + 2:].split()  # state, ppid, pgrp, session, ...


def _wait_for(check, what: str, timeout_s: float = 20.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not check():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.02)


@pytest.mark.integration
def test_a_forked_robot_looks_like_a_spawned_one(tmp_path, monkeypatch):
    monkeypatch.setenv("COVTRACK_LAUNCHER", "fork")
    fleet = Fleet(tmp_path)
    argv = _agent()
    try:
        child = fleet.spawn("agent-0", argv, Credentials("agent-0", SECRET).to_json())
        assert isinstance(child.proc, Forked)
        pid = child.proc.pid
        _wait_for(lambda: _proc(pid, "cmdline").rstrip("\0").split("\0")[:len(argv)] == argv,
                  "the robot's command line")
        shown = _proc(pid, "cmdline").rstrip("\0").split("\0")
        fd = int(shown[-1].removeprefix("--credentials-fd="))
        assert shown == [*argv, f"--credentials-fd={fd}"]
        state, ppid, pgrp, session = _stat(pid)[:4]
        assert (int(ppid), int(pgrp), int(session)) == (os.getpid(), pid, pid)
        assert os.readlink(f"/proc/{pid}/fd/0") == "/dev/null"
        assert os.readlink(f"/proc/{pid}/fd/1") == os.readlink(f"/proc/{pid}/fd/2") == str(
            tmp_path / "agent-0.log")
        server = fleet.server.proc.pid
        for who in (pid, server):  # the password: on no command line, in no environment
            assert SECRET not in _proc(who, "cmdline") + _proc(who, "environ")
        assert _proc(pid, "environ") == _proc(server, "environ")
        assert child.proc.poll() is None
        fleet.kill("agent-0")
        assert child.proc.poll() == -signal.SIGKILL
        fleet.check()  # a kill is not a crash
    finally:
        fleet.shutdown()
    assert fleet.server.proc.poll() == 0


@pytest.mark.integration
def test_the_robot_reads_its_credentials_and_its_exit_status_is_reported(tmp_path, monkeypatch):
    monkeypatch.setenv("COVTRACK_LAUNCHER", "fork")
    fleet = Fleet(tmp_path)
    try:
        child = fleet.spawn("agent-0", _agent(), Credentials("agent-1", SECRET).to_json())
        assert child.proc.wait(timeout=20) == 2
        with pytest.raises(RunAborted, match=r"agent-0 exited with status 2 .*credentials of "
                                             r"agent-1, not of agent-0"):
            fleet.check()
    finally:
        fleet.shutdown()


@pytest.mark.integration
def test_respawn_under_the_same_name_keeps_both_processes(tmp_path, monkeypatch):
    monkeypatch.setenv("COVTRACK_LAUNCHER", "fork")
    fleet = Fleet(tmp_path)
    with ProcessWatch(interval=0.02) as procs:
        try:
            first = fleet.spawn("agent-3", _agent(3)).proc
            _wait_for(lambda: len(procs.started_with("agent", "--id 3")) == 1, "the agent")
            fleet.kill("agent-3")
            second = fleet.spawn("agent-3", _agent(3)).proc
            assert first.pid != second.pid and second.poll() is None
            _wait_for(lambda: len(procs.started_with("agent", "--id 3")) == 2, "two agents")
        finally:
            fleet.shutdown(grace_s=2.0)
        assert [c.proc for c in fleet.retired] == [first]
        assert second.poll() == -signal.SIGTERM
    procs.assert_none_alive()


@pytest.mark.integration
def test_nothing_outlives_a_supervisor_killed_with_sigkill(tmp_path):
    """The server exits when its socket closes (the robot, which finds no router, gives up
    after 3 s or sees its parent gone)."""
    code = ("import os, sys, time\n"
            "from pathlib import Path\n"
            "from covtrack.supervisor.run.fleet import Fleet\n"
            "f = Fleet(Path(sys.argv[1]))\n"
            f"f.spawn('agent-0', {_agent(timeout_ms=3000)[:-2]!r} + ['--parent', "
            "str(os.getpid())])\n"
            "print(f.children['agent-0'].proc.pid, f.server.proc.pid, flush=True)\n"
            "time.sleep(60)\n")
    env = {**os.environ, "COVTRACK_LAUNCHER": "fork"}
    with ProcessWatch() as procs:
        sup = subprocess.Popen([sys.executable, "-c", code, str(tmp_path)], env=env, cwd=ROOT,
                               stdout=subprocess.PIPE, text=True)
        try:
            robot, server = map(int, sup.stdout.readline().split())
            _wait_for(lambda: {robot, server} <= {p.pid for p in procs.started}, "both seen")
            sup.kill()
            sup.wait()
            procs.assert_none_alive(grace_s=15.0)
        finally:
            procs.kill_survivors()


def test_spawn_switch_starts_new_interpreters(tmp_path, monkeypatch):
    monkeypatch.setenv("COVTRACK_LAUNCHER", "spawn")
    started = []
    monkeypatch.setattr(subprocess, "Popen", lambda argv, **kw: started.append((argv, kw)))
    fleet = Fleet(tmp_path)
    fleet.spawn("agent-0", _agent(), Credentials("agent-0", SECRET).to_json())
    (argv, kw), = started
    assert argv[:3] == PY and argv[-1] == f"--credentials-fd={kw['pass_fds'][0]}"
    assert fleet.server is None and not (tmp_path / "forkserver.log").exists()


def test_a_bad_launcher_is_one_line_and_writes_nothing(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("COVTRACK_LAUNCHER", "exec")
    out = tmp_path / "runs"
    assert main(["run", BASE, "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err == "covtrack: error: COVTRACK_LAUNCHER: must be fork or spawn, got 'exec'\n"
    assert not out.exists()


# --- the machine's process limits ---------------------------------------------------------------

def test_a_run_beyond_the_process_limit_is_one_line_and_writes_nothing(tmp_path, capsys,
                                                                        monkeypatch):
    monkeypatch.setattr(preflight, "_limits", lambda: [("RLIMIT_NPROC (ulimit -u)", 150, 20)])
    out = tmp_path / "runs"
    assert main(["run", BASE, "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err == ("covtrack: error: scenarios/base.toml: agents + targets = 18: the run needs "
                   "about 190 more tasks (10 threads per process), but RLIMIT_NPROC "
                   "(ulimit -u) = 150 and 20 are in use\n".replace("scenarios/base.toml", BASE))
    assert not out.exists()
    assert main(["run", BASE, "--centralized", "--set", "run.steps=1", "--out", str(out),
                 "--rerun", "off", "--no-progress"]) == 0  # one process: no limit applies


def test_rlimit_nproc_counts_for_a_user_other_than_root(monkeypatch):
    monkeypatch.setattr(preflight.os, "geteuid", lambda: 1000)
    monkeypatch.setattr(preflight.resource, "getrlimit", lambda _r: (300, 300))
    monkeypatch.setattr(preflight, "_cgroup_pids", lambda: None)
    monkeypatch.setattr(preflight, "_user_tasks", lambda uid: 7)
    assert preflight._limits() == [("RLIMIT_NPROC (ulimit -u)", 300, 7)]
    monkeypatch.setattr(preflight.os, "geteuid", lambda: 0)  # not enforced for root
    assert preflight._limits() == []


@pytest.mark.parametrize(("line", "folder"), [("0::/user.slice/run-1", "user.slice/run-1"),
                                               ("8:pids:/docker/abc", "pids/docker/abc")])
def test_cgroup_pids_max_v2_and_v1(tmp_path, line, folder):
    cgroup = tmp_path / "cgroup"
    cgroup.write_text(f"9:name=systemd:/\n4:memory:/x\n{line}\n")
    place = tmp_path / "sys" / folder
    place.mkdir(parents=True)
    (place / "pids.max").write_text("max\n")
    assert preflight._cgroup_pids(cgroup, tmp_path / "sys") is None  # unlimited
    (place / "pids.max").write_text("512\n")
    (place / "pids.current").write_text("40\n")
    assert preflight._cgroup_pids(cgroup, tmp_path / "sys") == (str(place / "pids.max"), 512, 40)


def test_the_real_limits_are_read_without_error():
    for name, limit, used in preflight._limits():
        assert isinstance(name, str) and limit > 0 and used >= 0



@pytest.mark.integration
def test_a_dead_fork_server_fails_the_run_naming_the_process(tmp_path, monkeypatch):
    monkeypatch.setenv("COVTRACK_LAUNCHER", "fork")
    fleet = Fleet(tmp_path)
    try:
        fleet.spawn("agent-0", _agent(timeout_ms=2000))
        fleet.server.proc.kill()
        fleet.server.proc.wait()
        try:
            child = fleet.spawn("agent-1", _agent(1))
        except ForkError as exc:
            assert "the fork server is gone" in str(exc)
        else:
            assert child.proc.poll() == 127 and child.proc.pid is None
            with pytest.raises(RunAborted, match="agent-1 exited with status 127"):
                fleet.check()
    finally:
        fleet.shutdown()


@pytest.mark.integration
def test_a_hung_fork_server_fails_the_pending_processes(tmp_path, monkeypatch):
    from covtrack.runtime import forkclient

    monkeypatch.setenv("COVTRACK_LAUNCHER", "fork")
    fleet = Fleet(tmp_path)
    with ProcessWatch() as procs:
        try:
            fleet.spawn("agent-0", _agent(timeout_ms=1000)).proc.wait(timeout=30)  # it is up
            monkeypatch.setattr(forkclient, "ANSWER_TIMEOUT_S", 0.5)
            os.kill(fleet.server.proc.pid, signal.SIGSTOP)
            first = fleet.spawn("agent-1", _agent(1, timeout_ms=1000)).proc
            second = fleet.spawn("agent-2", _agent(2, timeout_ms=1000)).proc
            assert (first.poll(), second.poll()) == (127, 127)
            assert first.pid is None and second.pid is None
        finally:
            os.kill(fleet.server.proc.pid, signal.SIGCONT)
            fleet.shutdown()
        procs.assert_none_alive(grace_s=15.0)  # what it forked late gives up on its own
