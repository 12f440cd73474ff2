"""Every way a run ends is told truthfully (summary.json's ``outcome``, ``error``,
``stopped_at_step``; the exit status; one line on stderr, never a traceback), a run directory has
one writer (``RunLock``), and a full disk never leaves a torn line or a lost summary.

Through the real command line: centralised runs (seconds), a distributed run that cannot reach
its router and one the barrier aborts.  A full disk is made twice: a writer that raises ENOSPC
after a byte budget (in this process), and the kernel's file size limit (RLIMIT_FSIZE, EFBIG) in
a subprocess.
"""

from __future__ import annotations

import errno
import json
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from covtrack.supervisor import cli
from covtrack.supervisor.output import rundir
from covtrack.supervisor.output.rundir import LOCK_NAME, RunDir, RunDirBusy, RunLock, read_steps
from tests.support.procs import default_sigint

ROOT = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-m", "covtrack"]
CENTRAL = ["run", "scenarios/base.toml", "--centralized", "--rerun", "off", "--no-progress"]
DIST = ["run", "scenarios/base.toml", "--rerun", "off", "--no-progress", "--set", "run.steps=3"]


def _cli(*args: str, timeout: float = 120, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=timeout,
                          cwd=ROOT, **kw)


def _summary(run: Path) -> dict:
    return json.loads((run / "summary.json").read_text())


def _one_line(err: str) -> str:
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err.strip()


def _snapshot(run: Path) -> dict[str, bytes]:
    return {str(p.relative_to(run)): p.read_bytes() for p in sorted(run.rglob("*"))
            if p.is_file()}


def _recorded(run: Path) -> int:
    return len(read_steps(run)) if (run / "steps.jsonl").exists() else 0


# -- failed, interrupted, aborted ---------------------------------------------------------------
def test_a_step_that_raises_ends_the_run_failed_with_its_error(tmp_path, monkeypatch, capsys):
    import covtrack.supervisor.run.central as central

    real, calls = central.simulate_step, []

    def step_that_fails(*args):
        calls.append(1)
        if len(calls) == 4:
            raise RuntimeError("the robot fell over")
        return real(*args)

    monkeypatch.setattr(central, "simulate_step", step_that_fails)
    code = cli.main([*CENTRAL, "--set", "run.steps=6", "--out", str(tmp_path), "--run-id", "f"])
    err = _one_line(capsys.readouterr().err)
    assert code == 1
    assert err == ("covtrack: error: run failed at step 3: the robot fell over (RuntimeError)")
    s = _summary(tmp_path / "f")
    assert (s["outcome"], s["error"]) == ("failed", "the robot fell over (RuntimeError)")
    assert (s["steps_completed"], s["stopped_at_step"]) == (3, 3)
    assert [r["step"] for r in read_steps(tmp_path / "f")] == [0, 1, 2]


def test_a_completed_run_says_so_with_no_error(tmp_path):
    res = _cli(*CENTRAL, "--set", "run.steps=2", "--out", str(tmp_path), "--run-id", "ok")
    assert (res.returncode, res.stderr) == (0, "")
    s = _summary(tmp_path / "ok")
    assert (s["outcome"], s["error"], s["stopped_at_step"], s["steps_completed"]) == (
        "completed", None, None, 2)


def test_sigint_interrupts_a_centralised_run_with_exit_status_130(tmp_path):
    run = tmp_path / "i"
    p = subprocess.Popen([*CLI, *CENTRAL, "--set", "run.steps=100000", "--out", str(tmp_path),
                          "--run-id", "i"], cwd=ROOT, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, preexec_fn=default_sigint)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and _recorded(run) < 3:
        time.sleep(0.05)
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=60)
    s = _summary(run)
    n = len(read_steps(run))
    assert p.returncode == 130
    assert _one_line(err) == f"covtrack: run interrupted at step {n}"
    assert (s["outcome"], s["error"]) == ("interrupted", "interrupted by the user")
    assert s["steps_completed"] == s["stopped_at_step"] == n >= 3
    rows = (run / "metrics.csv").read_text().splitlines()
    assert len(rows) == n + 1  # the header and one row per recorded step, no more
    lines = out.splitlines()
    assert lines[0] == f"interrupted: {n} steps -> {run}"
    assert lines[1].startswith(f"last recorded step {n - 1}: covered ")


def test_a_distributed_run_that_cannot_reach_its_router_fails(tmp_path):
    res = _cli(*DIST, "--connect", "tcp/127.0.0.1:1", "--connect-timeout-ms", "500",
               "--out", str(tmp_path), "--run-id", "noroute")
    err = _one_line(res.stderr)
    s = _summary(tmp_path / "noroute")
    assert res.returncode == 1
    assert s["outcome"] == "failed" and (s["steps_completed"], s["stopped_at_step"]) == (0, 0)
    assert s["error"].startswith('cannot open a Zenoh client session on ["tcp/127.0.0.1:1"]')
    assert s["error"].endswith("(ConnectionError)") and ".rs:" not in s["error"]
    assert err == f"covtrack: error: run failed at step 0: {s['error']}"


def test_a_run_the_barrier_gives_up_is_aborted(tmp_path):
    """No step can complete within 1 ms, and one attempt is all it may have."""
    res = _cli(*DIST, "--step-timeout", "0.001", "--set", "faults.max_attempts=1",
               "--out", str(tmp_path), "--run-id", "ab")
    s = _summary(tmp_path / "ab")
    assert res.returncode == 1
    assert (s["outcome"], s["error"], s["stopped_at_step"]) == (
        "aborted", "step 0 failed 1 times", 0)
    assert _one_line(res.stderr) == "covtrack: error: run aborted at step 0: step 0 failed 1 times"


@pytest.mark.parametrize("args, says", [
    (["--connect", "garbage"], "--connect 'garbage': Endpoints must be of the form"),
    (["--zenoh-config", "missing.json5"], "missing.json5"),
    (["--run-id", "bad id"], "bad id"),
    (["--rerun", "connect", "--rerun-connect", "rerun+http://127.0.0.1:1/proxy"],
     "--rerun connect: no Rerun viewer at rerun+http://127.0.0.1:1/proxy (Connection refused)"),
    (["--rerun", "connect", "--rerun-connect", "garbage"],
     "--rerun connect: no Rerun viewer at garbage (not a viewer URL such as "),
])
def test_a_bad_input_is_refused_with_status_2_and_no_run_directory(tmp_path, args, says):
    res = _cli(*DIST, "--out", str(tmp_path / "runs"), *(["--run-id", "x"] if "--run-id"
                                                          not in args else []), *args)
    assert res.returncode == 2
    assert _one_line(res.stderr).startswith("covtrack: error: ") and says in res.stderr
    assert not (tmp_path / "runs").exists()


def test_a_centralised_run_with_no_viewer_to_connect_to_is_refused_at_once(tmp_path):
    res = _cli(*CENTRAL, "--rerun", "connect", "--rerun-connect", "rerun+http://127.0.0.1:1",
               "--out", str(tmp_path / "runs"), "--run-id", "v", timeout=30)
    assert res.returncode == 2
    assert _one_line(res.stderr).startswith(
        "covtrack: error: --rerun connect: no Rerun viewer at rerun+http://127.0.0.1:1 (")
    assert not (tmp_path / "runs").exists()


def test_the_supervisor_alone_refuses_a_bad_endpoint_before_writing(tmp_path):
    res = _cli("supervisor", "scenarios/base.toml", "--run-id", "sup", "--out", str(tmp_path),
               "--rerun", "off", "--connect", "garbage")
    assert res.returncode == 2 and "Endpoints must be of the form" in _one_line(res.stderr)
    assert list(tmp_path.iterdir()) == []


# -- one writer ------------------------------------------------------------------------------
def _torn_run(tmp_path: Path) -> Path:
    """A finished 3-step run, then a torn record and an extra metrics row as after a crash."""
    res = _cli(*CENTRAL, "--set", "run.steps=3", "--out", str(tmp_path), "--run-id", "r")
    assert res.returncode == 0, res.stderr
    run = tmp_path / "r"
    with open(run / "metrics.csv", "a") as f:
        f.write("3,1.0\r\n")
    with open(run / "steps.jsonl", "a") as f:
        f.write('{"step":3,"ag')
    return run


def test_resume_is_refused_while_another_writer_holds_the_lock(tmp_path):
    run = _torn_run(tmp_path)
    before = _snapshot(run)
    lock = RunLock(run)
    try:
        held = _snapshot(run)
        res = _cli("resume", str(run), "--rerun", "off", "--no-progress")
        assert res.returncode == 2
        assert _one_line(res.stderr) == (
            f"covtrack: error: {run}: another covtrack process (pid {os.getpid()}) is writing "
            f"this run directory (it holds {run / LOCK_NAME})")
        assert _snapshot(run) == held  # byte for byte: nothing cut, nothing made
        assert {k: v for k, v in held.items() if k != LOCK_NAME} == {
            k: v for k, v in before.items() if k != LOCK_NAME}
    finally:
        lock.release()
    res = _cli("resume", str(run), "--rerun", "off", "--no-progress")  # the lock is free now:
    assert res.returncode == 2 and "already complete (3 steps)" in res.stderr  # it cut the tail
    assert (run / "steps.jsonl").read_text().endswith("\n")
    assert len((run / "metrics.csv").read_text().splitlines()) == 4


def test_a_second_writer_of_a_run_directory_is_refused(tmp_path):
    first = RunDir(tmp_path / "w")
    with pytest.raises(RunDirBusy, match=r"another covtrack process \(pid \d+\) is writing"):
        RunDir(tmp_path / "w", resume=True)
    first.close()
    RunDir(tmp_path / "w", resume=True).close()  # released: the next writer may go on
    assert (tmp_path / "w" / LOCK_NAME).read_text() == f"{os.getpid()}\n"


# -- a full disk ------------------------------------------------------------------------------
def _fill_disk_after(monkeypatch, budget: int, only: str | None) -> None:
    """``os.write`` as on a disk with ``budget`` bytes free (for files named ``only``, or every
    file): a short write to the limit, then ENOSPC."""
    left = {"n": budget}
    real = rundir._raw_write

    def write(fd: int, data: bytes) -> int:
        name = os.path.basename(os.readlink(f"/proc/self/fd/{fd}"))
        if only is not None and name != only:
            return real(fd, data)
        if left["n"] <= 0:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        n = real(fd, data[:left["n"]])
        left["n"] -= n
        return n

    monkeypatch.setattr(rundir, "_raw_write", write)


def _record_sizes() -> list[int]:
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        res = _cli(*CENTRAL, "--set", "run.steps=5", "--out", d, "--run-id", "ref")
        assert res.returncode == 0, res.stderr
        return [len(line) for line in (Path(d) / "ref" / "steps.jsonl").read_bytes()
                .splitlines(keepends=True)]


@pytest.fixture(scope="module")
def sizes() -> list[int]:
    return _record_sizes()


def test_a_full_disk_ends_the_run_failed_with_one_line_and_no_torn_record(
        tmp_path, monkeypatch, capsys, sizes):
    _fill_disk_after(monkeypatch, sizes[0] + sizes[1] + sizes[2] // 2, only="steps.jsonl")
    code = cli.main([*CENTRAL, "--set", "run.steps=5", "--out", str(tmp_path), "--run-id", "d"])
    run = tmp_path / "d"
    err = _one_line(capsys.readouterr().err)
    line = f"disk full writing {run / 'steps.jsonl'}: [Errno 28] No space left on device"
    s = _summary(run)
    assert code == 1 and err == f"covtrack: error: run failed at step 2: {line}"
    assert (s["outcome"], s["error"], s["steps_completed"], s["stopped_at_step"]) == (
        "failed", line, 2, 2)
    data = (run / "steps.jsonl").read_bytes()
    assert len(data) == sizes[0] + sizes[1] and data.endswith(b"\n")  # the torn part cut off
    assert len((run / "metrics.csv").read_text().splitlines()) == 3  # its row cut too


def test_a_disk_too_full_for_the_summary_too_says_it_in_one_line(tmp_path, monkeypatch, capsys,
                                                                 sizes):
    budget = sizes[0] + 2000  # the header, the first record, then not one more step
    _fill_disk_after(monkeypatch, budget, only=None)
    code = cli.main([*CENTRAL, "--set", "run.steps=5", "--out", str(tmp_path), "--run-id", "s"])
    run = tmp_path / "s"
    err = _one_line(capsys.readouterr().err)
    assert code == 1
    assert err.startswith(f"covtrack: error: disk full writing {run / 'summary.json'}: "
                          "[Errno 28] No space left on device (the run failed: disk full "
                          f"writing {run}/")
    assert not (run / "summary.json").exists() and not (run / "summary.json.tmp").exists()
    records = read_steps(run)
    assert (run / "steps.jsonl").read_bytes().endswith(b"\n") and len(records) >= 1
    assert len((run / "metrics.csv").read_text().splitlines()) == len(records) + 1


def _limit_file_size(limit: int):
    def preexec() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # EFBIG instead of being killed
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return preexec


def test_the_kernels_file_size_limit_fails_the_run_at_the_step_that_did_not_fit(tmp_path, sizes):
    limit = sizes[0] + sizes[1] + sizes[2] // 2  # only steps.jsonl grows past it
    res = _cli(*CENTRAL, "--set", "run.steps=5", "--out", str(tmp_path), "--run-id", "k",
               preexec_fn=_limit_file_size(limit))
    run = tmp_path / "k"
    line = f"cannot write {run / 'steps.jsonl'}: [Errno 27] File too large"
    s = _summary(run)
    assert res.returncode == 1
    assert _one_line(res.stderr) == f"covtrack: error: run failed at step 2: {line}"
    assert (s["outcome"], s["error"], s["steps_completed"]) == ("failed", line, 2)
    data = (run / "steps.jsonl").read_bytes()
    assert len(data) == sizes[0] + sizes[1] and data.endswith(b"\n")
    assert len((run / "metrics.csv").read_text().splitlines()) == 3
