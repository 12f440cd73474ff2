"""tests.support.procs: descendants are recorded by pid, an orphan is reported, pids are not
confused with later processes of the same number."""

from __future__ import annotations

import os
import subprocess

import pytest

from tests.support.procs import Proc, ProcessWatch, is_alive


def test_an_orphaned_grandchild_is_recorded_and_reported():
    with ProcessWatch(interval=0.05) as procs:
        # sh starts a long sleep in the background and exits: the sleep is orphaned
        subprocess.run(["sh", "-c", "sleep 30 & sleep 1"], timeout=20)
    try:
        (orphan,) = [p for p in procs.started if p.cmdline == "sleep 30"]
        (sh,) = procs.started_with("sh", "-c")
        assert not is_alive(sh)
        with pytest.raises(AssertionError, match=f"pid {orphan.pid}: sleep 30"):
            procs.assert_none_alive(grace_s=0.2)
    finally:
        procs.kill_survivors()
    procs.assert_none_alive(grace_s=5.0)
    assert not is_alive(orphan)


def test_processes_that_exit_pass_and_earlier_ones_are_not_counted():
    before = subprocess.Popen(["sleep", "30"])
    try:
        with ProcessWatch(interval=0.05) as procs:
            subprocess.run(["sh", "-c", "sleep 0.5"], timeout=20)
        seen = {p.cmdline for p in procs.started}
        assert "sh -c sleep 0.5" in seen and "sleep 30" not in seen
        procs.assert_none_alive(grace_s=1.0)
    finally:
        before.kill()
        before.wait()


def test_a_pid_is_alive_only_with_its_own_start_time():
    start = int(open(f"/proc/{os.getpid()}/stat", "rb").read().rsplit(b")", 1)[1].split()[19])
    assert is_alive(Proc(os.getpid(), start, "pytest"))
    assert not is_alive(Proc(os.getpid(), start + 1, "pytest"))
