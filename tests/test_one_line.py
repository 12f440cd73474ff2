"""One line, always: a write error with a Rerun recording on (Rerun's own Rust log lines are
silenced, ``supervisor.output.extras.import_sink``), and inputs refused before anything is
written (a run id longer than 64 characters, an ``--out`` that cannot hold a run directory,
``--kill`` ids that are not canonical decimals)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-m", "covtrack"]


def _covtrack(*args: str, timeout: float = 180) -> subprocess.CompletedProcess:
    return subprocess.run([*CLI, *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=timeout, stdin=subprocess.DEVNULL)


@pytest.fixture
def tiny_fs(tmp_path):
    """A 300 KiB tmpfs the test mounts and unmounts (skipped where it cannot mount)."""
    where = tmp_path / "tiny"
    where.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=300k", "tmpfs", str(where)],
                          capture_output=True, text=True)
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.strip() or done.returncode}")
    try:
        yield where
    finally:
        subprocess.run(["umount", "-l", str(where)], capture_output=True)


@pytest.mark.integration
def test_a_full_disk_with_a_recording_is_one_line_for_run_and_resume(tiny_fs):
    run = _covtrack("run", "base", "--set", "run.steps=400", "--out", str(tiny_fs),
                    "--run-id", "full", "--no-progress")  # --rerun: the default, a file
    assert run.returncode == 1, run.stderr
    assert "\x1b[" not in run.stderr and run.stderr.count("\n") == 1, run.stderr
    assert run.stderr.startswith("covtrack: error: disk full writing "), run.stderr
    assert (tiny_fs / "full" / "recording.rrd").exists()  # the recording was on
    resume = _covtrack("resume", str(tiny_fs / "full"), "--no-progress")
    assert resume.returncode != 0, resume.stderr
    assert "\x1b[" not in resume.stderr and resume.stderr.count("\n") == 1, resume.stderr
    assert resume.stderr.startswith("covtrack: error: "), resume.stderr


@pytest.mark.parametrize("args, line", [
    (["--run-id", "a" * 65], "covtrack: error: --run-id: invalid run id 'aaaaaaaaaaaaaaaaaaaa"
     "aaaaaaaaaaaaaaaa...: 65 characters, at most 64\n"),
    (["--run-id", "a" * 300], "covtrack: error: --run-id: invalid run id 'aaaaaaaaaaaaaaaaaaa"
     "aaaaaaaaaaaaaaaaa...: 300 characters, at most 64\n"),
    (["--out", "/proc/covtrack-x"], "covtrack: error: --out: /proc/covtrack-x: cannot hold a "
     "run directory: No such file or directory\n"),
    (["--kill", "agent:03@step:10"], "covtrack: error: --kill agent:03@step:10: faults.kill[0]: "
     "expected kind:id with kind one of ('agent', 'target', 'supervisor') and id a decimal "
     "number without leading zeros (agent:3), got 'agent:03'\n"),
    (["--kill", "agent:3@step:010"], "covtrack: error: --kill agent:3@step:010: faults.kill[0]: "
     "expected kind:id@step:k with decimal numbers without leading zeros, e.g. "
     "agent:3@step:10, got 'agent:3@step:010'\n"),
])
def test_bad_inputs_are_refused_before_anything_is_written(tmp_path, args, line):
    out = tmp_path / "runs"
    argv = ["run", "base", "--out", str(out), "--rerun", "off", *args]
    done = _covtrack(*argv, timeout=60)
    assert (done.returncode, done.stderr) == (2, line)
    assert not out.exists()
    assert not Path("/proc/covtrack-x").exists()
