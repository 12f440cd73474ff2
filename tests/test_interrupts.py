"""Interrupts: a signal that lands while a step is written takes effect after it
(``interrupts_deferred``); a Ctrl-C at any point of a distributed run's life, or two of them,
stops it promptly with a true summary, exit status 130 and no child left (the real command line;
the times from signal to exit are printed, see ``pytest -s``)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from covtrack.supervisor.output.interrupts import interrupts_deferred
from tests.support.procs import ProcessWatch, default_sigint, importing_zenoh, steps_written


class OtherThread:
    """A thread started before the block (as Zenoh's are: a thread started inside would inherit
    the block's signal mask); ``send`` directs a signal at it, as the kernel may pick any
    thread of the process for a process-wide signal."""

    def __enter__(self):
        self.stop = threading.Event()
        self.t = threading.Thread(target=self.stop.wait, daemon=True)
        self.t.start()
        return self

    def send(self, sig: int) -> None:
        signal.pthread_kill(self.t.ident, sig)
        time.sleep(0.05)  # its C handler ran there; Python's own handler runs in the main thread

    def __exit__(self, *exc):
        self.stop.set()
        self.t.join()


@pytest.fixture
def sigint_default():
    """SIGINT as an interactive Python has it (a suite started in the background ignores it)."""
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, old)


def test_a_sigint_to_another_thread_waits_for_the_end_of_the_block(sigint_default):
    done = []
    with OtherThread() as other, pytest.raises(KeyboardInterrupt):
        with interrupts_deferred():
            other.send(signal.SIGINT)
            for _ in range(1000):  # bytecodes run: Python had every chance to run a handler
                pass
            done.append("written")
    assert done == ["written"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_a_sigterm_goes_to_the_handler_that_was_in_place(monkeypatch):
    got = []
    old = signal.signal(signal.SIGTERM, lambda signum, _frame: got.append(signum))
    try:
        with OtherThread() as other:
            with interrupts_deferred():
                other.send(signal.SIGTERM)
                assert got == []
            assert got == [signal.SIGTERM]
    finally:
        signal.signal(signal.SIGTERM, old)


def test_an_ignored_sigint_stays_ignored():
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with OtherThread() as other:
            with interrupts_deferred():
                other.send(signal.SIGINT)
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, old)


def test_nothing_is_delivered_without_a_signal(sigint_default):
    with interrupts_deferred():
        pass
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


# -- a Ctrl-C at any point of a distributed run's life, through the real command line ---------
ROOT = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-m", "covtrack"]
# seconds after covtrack's imports began (Zenoh's library is mapped: Python's own start-up, which
# no program can handle a signal in, is over): the imports, the checks, the router and the
# robots starting, the supervisor connecting, the first steps (a base run starts in 1-3 s)
DELAYS = (0.0, 0.4, 0.8, 1.2, 1.7, 2.4)
QUICK = ()  # the default test run's point is the shutdown's (below); every point: make test-slow
EXIT_BOUND_S = 10.0  # generous: the times measured are printed (pytest -s), not asserted




def _interrupt(tmp_path: Path, when, steps: int = 500, second_after: float | None = None,
               env: dict | None = None):
    """Start ``covtrack run`` (base, ``steps`` steps), SIGINT it once ``when(run, t)`` holds (t:
    seconds since the start), and a second time ``second_after`` s later; returns (status,
    stderr, run directory, seconds from the first signal to the exit)."""
    run_id = f"int{os.getpid()}x{time.monotonic_ns()}"
    run = tmp_path / run_id
    cmd = [*CLI, "run", "scenarios/base.toml", "--set", f"run.steps={steps}", "--out",
           str(tmp_path), "--run-id", run_id, "--rerun", "off", "--no-progress"]
    with ProcessWatch(interval=0.05) as procs:
        p = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                             text=True, preexec_fn=default_sigint,
                             env=None if env is None else {**os.environ, **env})
        try:
            while not importing_zenoh(p.pid) and p.poll() is None:
                time.sleep(0.002)
            t0 = time.monotonic()
            while not when(run, time.monotonic() - t0) and p.poll() is None:
                time.sleep(0.005)
            sent = time.monotonic()
            _interrupt.exited_first = p.poll() is not None  # the moment came after its end
            p.send_signal(signal.SIGINT)
            if second_after is not None:
                time.sleep(second_after)
                p.send_signal(signal.SIGINT)
            _, err = p.communicate(timeout=60)
            took = time.monotonic() - sent
        except BaseException:
            procs.kill_survivors()
            raise
        procs.stop()
        try:
            procs.assert_none_alive(grace_s=5.0)  # checked before anything is killed
        finally:
            procs.kill_survivors()
    return p.returncode, err, run, took


def _check_interrupted(code: int, err: str, run: Path, took: float) -> None:
    assert "Traceback" not in err and err.count("\n") == 1, err
    assert code == 130, err
    assert took < EXIT_BOUND_S, took
    if not run.exists():  # interrupted before the run directory was made: nothing written
        assert err == "covtrack: interrupted\n"
        return
    summary = json.loads((run / "summary.json").read_text())
    assert (summary["outcome"], summary["error"]) == ("interrupted", "interrupted by the user")
    assert summary["steps_completed"] == summary["stopped_at_step"] == steps_written(run)
    assert summary["interrupted"] is True
    assert err == f"covtrack: run interrupted at step {steps_written(run)}\n"


def _check_after_last_step(code: int, err: str, run: Path, took: float, steps: int,
                           plots: bool = False) -> None:
    """Every step written: the run completed, and the Ctrl-C is not lost (status 130, one
    line naming what was skipped and the command that does it)."""
    assert code == 130, err
    assert "Traceback" not in err and err.count("\n") == 1, err
    assert took < 2.0, took
    summary = json.loads((run / "summary.json").read_text())
    assert (summary["outcome"], summary["interrupted"]) == ("completed", True)
    assert summary["steps_completed"] == steps_written(run) == steps
    assert summary["stopped_at_step"] is None and summary["error"] is None
    assert err.startswith("covtrack: run interrupted after its last step (every step is "
                          "written)"), err
    if plots and not summary["plots"]:  # plots on, and the Ctrl-C came before they were drawn
        assert f"plots not drawn (interrupted): covtrack plot {run}" in summary["warnings"]
        assert err.endswith(f"; plots not drawn: covtrack plot {run}\n"), err


@pytest.mark.integration
@pytest.mark.parametrize("point", [
    pytest.param(name, marks=() if name in QUICK else pytest.mark.slow)
    for name in [f"{d}s" for d in DELAYS] + ["step1", "step6"]])
def test_a_sigint_at_any_point_stops_a_distributed_run(tmp_path, point):
    if point.endswith("s"):
        delay = float(point[:-1])
        when = lambda run, t: t >= delay  # noqa: E731
    else:
        n = int(point[4:])
        when = lambda run, t: steps_written(run) >= n  # noqa: E731
    code, err, run, took = _interrupt(tmp_path, when)
    print(f"\nSIGINT at {point}: exit {code} {took:.3f} s after the signal")
    _check_interrupted(code, err, run, took)


@pytest.mark.integration
def test_a_sigint_during_shutdown_is_not_lost(tmp_path):
    """The last step is written, the run is ending (Stop, children, plots, summary): a Ctrl-C
    now leaves the data complete (``completed``), marks the summary ``interrupted`` and ends
    with status 130 within 2 s, with one line."""
    code, err, run, took = _interrupt(tmp_path, lambda run, t: steps_written(run) >= 3, steps=3,
                                      env={"COVTRACK_PLOTS": "on"})
    print(f"\nSIGINT at shutdown: exit {code} {took:.3f} s after the signal")
    _check_after_last_step(code, err, run, took, 3, plots=True)


@pytest.mark.integration
@pytest.mark.slow
@pytest.mark.parametrize("after_s", [0.0, 0.05, 0.2, 0.5, 0.9])
def test_a_sigint_at_any_moment_of_the_shutdown_is_not_lost(tmp_path, after_s):
    """As above, at moments spread over the shutdown, each three times; a second Ctrl-C
    0.1 s later changes nothing."""
    for i in range(3):
        def when(run, t, mark={}):  # noqa: B006 - the moment the last step was written
            if steps_written(run) < 3:
                return False
            mark.setdefault("t", t)
            return t - mark["t"] >= after_s

        code, err, run, took = _interrupt(tmp_path / str(i), when, steps=3,
                                          second_after=0.1 if i == 2 else None,
                                          env={"COVTRACK_PLOTS": "on"})
        print(f"\nSIGINT {after_s} s after the last step: exit {code} {took:.3f} s")
        if _interrupt.exited_first:  # the command had ended: nothing to interrupt
            summary = json.loads((run / "summary.json").read_text())
            assert (code, err, summary["interrupted"]) == (0, "", False)
            continue
        _check_after_last_step(code, err, run, took, 3, plots=True)


INTERPRETERS_OWN = ("", "Fatal Python error: init_import_site")


@pytest.mark.integration
@pytest.mark.slow
@pytest.mark.parametrize("at_ms", [30, 40, 80])
def test_a_sigint_in_the_first_milliseconds(tmp_path, at_ms):
    """A Ctrl-C 30, 40 or 80 ms after ``covtrack run`` starts (its process, not its imports),
    five times each: exit 130 and one line, unless it landed before covtrack's first line,
    in Python's own start-up (killed by SIGINT with nothing said, or Python's
    ``init_import_site`` error while it runs the venv's ``.pth`` files, docs/faults.md)."""
    seen = []
    for i in range(5):
        run_id = f"early{i}"
        cmd = [*CLI, "run", "scenarios/base.toml", "--set", "run.steps=3", "--out",
               str(tmp_path), "--run-id", run_id, "--rerun", "off", "--no-progress"]
        p = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                             text=True, preexec_fn=default_sigint)
        time.sleep(at_ms / 1e3)
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=60)
        if p.returncode == -signal.SIGINT and err == "" or \
                err.startswith(INTERPRETERS_OWN[1]):
            seen.append("python")
            continue
        seen.append(p.returncode)
        assert "Traceback" not in err and err.count("\n") == 1, err
        assert p.returncode == 130, err
        if (tmp_path / run_id / "summary.json").is_file():
            _check_interrupted(p.returncode, err, tmp_path / run_id, 0.0)
        else:
            assert err == "covtrack: interrupted\n"
    print(f"\nSIGINT at {at_ms} ms: {seen}")


@pytest.mark.integration
@pytest.mark.slow
@pytest.mark.parametrize("gap_s", [0.0, 0.15])
def test_ctrl_c_twice_gives_a_summary_and_no_traceback(tmp_path, gap_s):
    code, err, run, took = _interrupt(tmp_path, lambda run, t: steps_written(run) >= 2,
                                      second_after=gap_s)
    print(f"\nSIGINT twice, {gap_s} s apart: exit {code} {took:.3f} s after the first")
    _check_interrupted(code, err, run, took)


SWALLOWING_IMPORT = '''
import os, signal, sys, time, weakref

class Finder:  # importing the CLI runs a weakref callback, and the Ctrl-C lands inside it
    def find_spec(self, name, path=None, target=None):
        if name == "covtrack.supervisor.cli":
            class X:
                pass
            x = X()
            keep = weakref.ref(x, lambda _: (os.kill(os.getpid(), signal.SIGINT), time.sleep(2)))
            del x
        return None

sys.meta_path.insert(0, Finder())
from covtrack.entry import main
sys.argv = ["covtrack", "--version"]
sys.exit(main())
'''


def test_a_ctrl_c_that_python_drops_inside_an_import_callback_still_stops_the_command():
    """Python prints a KeyboardInterrupt raised in a weakref callback as "Exception ignored" and
    goes on (seen once in CI: importlib's module-lock callback during ``covtrack run``'s imports;
    the run then completed with status 0): the command must still end with status 130."""
    p = subprocess.run([sys.executable, "-c", SWALLOWING_IMPORT], cwd=ROOT, capture_output=True,
                       text=True, timeout=60, preexec_fn=default_sigint)
    assert (p.returncode, p.stderr, p.stdout) == (130, "covtrack: interrupted\n", "")
