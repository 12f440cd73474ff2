"""The end of a run (supervisor/output/report.py) and the progress bar (progress.py): what is
printed, with a fake clock for the bar's times."""

from __future__ import annotations

import io
import json
import os
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from covtrack.supervisor.output import report
from covtrack.supervisor.output.progress import Progress, duration

ROOT = Path(__file__).resolve().parents[1]


class Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def test_startup_is_a_line_of_its_own_and_not_in_the_step_time():
    clock, out = Clock(), io.StringIO()
    bar = Progress(5, "steps", stream=out, clock=clock, recent=3)
    clock.t += 7.5  # start-up: processes appearing
    bar.ready()
    for dt in (0.040, 0.050, 0.200, 0.045, 0.046):
        clock.t += dt
        bar.update()
    lines = out.getvalue().splitlines()
    assert lines[0] == "start-up: 7.5 s"
    assert lines[-1] == ("[##############################] 5/5 steps  0.4 s, "
                         "46.0 ms/step (median of 3)")  # the median of the last 3: 0.2 ignored


def test_off_a_terminal_the_first_bar_waits_for_more_than_the_slow_first_step():
    """make run's log showed '1/60 steps ... ETA 20.3 s, 344.7 ms/step (median of 1)' for a run
    that ended 2 s later: the first step is slow, its line alone gave a wrong ETA."""
    clock, out = Clock(), io.StringIO()
    bar = Progress(100, "steps", stream=out, clock=clock)
    bar.ready(1.0)
    for dt in [0.35] + [0.03] * 99:
        clock.t += dt
        bar.update()
    lines = out.getvalue().splitlines()
    assert lines[0] == "start-up: 1.0 s"
    assert not any(line.startswith("[") and " 1/100 " in line for line in lines)
    first = next(line for line in lines if line.startswith("["))
    # 2 s after ready: 0.35 + 55 x 0.03 s, step 56; 44 steps left x 30 ms = 1.3 s
    assert first.startswith("[################..............] 56/100 steps  2.0 s, ")
    assert first.endswith("ETA 1.3 s, 30.0 ms/step (median of 10)"), first


def test_elapsed_and_eta_from_the_recent_median():
    clock = Clock()
    bar = Progress(100, "steps", stream=io.StringIO(), clock=clock)
    bar.ready(2.0)
    for _ in range(40):
        clock.t += 0.5
        bar.update()
    assert bar.line(clock.t) == ("[############..................] 40/100 steps  20.0 s, "
                                 "ETA 30.0 s, 500.0 ms/step (median of 10)")
    assert duration(3725) == "1:02:05" and duration(59.94) == "59.9 s" and duration(80) == "1:20"


def test_without_ready_the_first_step_counts_from_the_bar_and_a_disabled_bar_is_silent():
    clock, out = Clock(), io.StringIO()
    bar = Progress(2, "cases", stream=out, clock=clock, enabled=False)
    clock.t += 1.0
    bar.update()
    assert bar.line(clock.t).endswith("1.0 s, ETA 1.0 s, 1000.0 ms/case (median of 1)")
    bar.ready()
    assert out.getvalue() == ""


def _summary(**final) -> dict:
    return {"steps_completed": 60, "params": {"n_targets": 12},
            "final": {"targets_covered": 12, "sum_dist_to_center": 12.3184,
                      "cost_H": 24.75689, "connected": True, **final},
            "plots": ["final_layout.png", "metrics.png"]}


def test_final_line_names_the_four_figures():
    assert report.final_line(_summary()) == (
        "final step 59: covered 12/12, sum d = 12.318 m, H = 24.757 m^4, connected")
    line = report.final_line(_summary(connected=False, sum_dist_to_center=float("nan")))
    assert line.endswith("sum d = n/a m, H = 24.757 m^4, NOT connected")
    assert report.final_line({"steps_completed": 0, "final": {}}) is None
    stopped = report.final_line({**_summary(), "outcome": "interrupted", "steps_completed": 7})
    assert stopped.startswith("last recorded step 6: covered 12/12")


def test_end_lines_name_the_plots_and_a_command_that_opens_the_recording(tmp_path):
    run = tmp_path / "r"
    (run / "plots").mkdir(parents=True)
    lines = report.end_lines(_summary(), run)
    assert lines[1] == f"plots: {run}/plots/final_layout.png {run}/plots/metrics.png"
    assert len(lines) == 2  # no recording: no command
    (run / "recording.rrd").write_bytes(b"RRF2")
    cmd = report.end_lines(_summary(), run)[2]
    assert cmd.startswith("open the recording: ")
    argv = shlex.split(cmd.removeprefix("open the recording: ").split("   (or:")[0])
    assert argv[-1] == str(run / "recording.rrd")
    exe = Path(argv[0]) if "/" in argv[0] else None
    assert exe is None or exe.is_file()  # ready to paste: the viewer that is installed here


@pytest.mark.plots
def test_a_run_prints_the_final_metrics_and_the_plots(tmp_path):
    res = subprocess.run(
        [sys.executable, "-m", "covtrack", "run", "scenarios/base.toml", "--centralized",
         "--set", "run.steps=4", "--out", str(tmp_path), "--run-id", "e", "--rerun", "off",
         "--no-progress"], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert res.returncode == 0, res.stderr
    lines = res.stdout.splitlines()
    assert lines[0] == f"completed: 4 steps -> {tmp_path / 'e'}"
    assert lines[1].startswith("final step 3: covered ") and "/12, sum d = " in lines[1]
    assert lines[2].startswith("plots: ") and lines[2].count(".png") == 4
    assert len(lines) == 3  # --rerun off: no recording to open


@pytest.mark.parametrize("value", ["off", "maybe"])
def test_covtrack_plots_off_draws_none_and_another_value_is_refused(tmp_path, value):
    env = {**os.environ, "COVTRACK_PLOTS": value}
    res = subprocess.run(
        [sys.executable, "-m", "covtrack", "run", "scenarios/base.toml", "--centralized",
         "--set", "run.steps=2", "--out", str(tmp_path), "--run-id", "e", "--rerun", "off",
         "--no-progress"], capture_output=True, text=True, timeout=120, cwd=ROOT, env=env)
    if value == "off":
        assert res.returncode == 0, res.stderr
        assert len(res.stdout.splitlines()) == 2  # no "plots:" line
        assert json.loads((tmp_path / "e" / "summary.json").read_text())["plots"] == []
        assert list((tmp_path / "e" / "plots").iterdir()) == []
    else:
        assert res.returncode == 2
        assert res.stderr == "covtrack: error: COVTRACK_PLOTS='maybe': expected on or off\n"
        assert not (tmp_path / "e").exists()


def test_a_bad_covtrack_plots_value_stops_resume_and_sweep_before_they_touch_anything(tmp_path):
    def covtrack(*args: str, plots: str = "maybe"):
        return subprocess.run([sys.executable, "-m", "covtrack", *args], capture_output=True,
                              text=True, timeout=120, cwd=ROOT,
                              env={**os.environ, "COVTRACK_PLOTS": plots})

    made = covtrack("run", "scenarios/base.toml", "--centralized", "--set", "run.steps=2",
                    "--out", str(tmp_path), "--run-id", "e", "--rerun", "off", "--no-progress",
                    plots="off")
    assert made.returncode == 0, made.stderr
    steps = (tmp_path / "e" / "steps.jsonl").read_bytes()
    (tmp_path / "e" / "steps.jsonl").write_bytes(steps[:len(steps) // 2])  # a cut run
    old = tmp_path / "sweeps" / "velocity"
    old.mkdir(parents=True)
    (old / "sweep.json").write_text("{}")  # an earlier sweep's output
    line = "covtrack: error: COVTRACK_PLOTS='maybe': expected on or off\n"
    for args in (("resume", str(tmp_path / "e"), "--no-progress"),
                 ("sweep", "velocity", "--out", str(tmp_path / "sweeps"), "--no-progress")):
        res = covtrack(*args)
        assert (res.returncode, res.stderr) == (2, line), args
    assert (tmp_path / "e" / "steps.jsonl").read_bytes() == steps[:len(steps) // 2]
    assert (old / "sweep.json").read_text() == "{}"


class Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_an_unfinished_bar_on_a_terminal_leaves_no_half_line_before_an_error():
    clock, out = Clock(), Tty()
    bar = Progress(10, "steps", stream=out, clock=clock)
    clock.t += 1.0
    bar.update()  # 1/10: drawn, the line not ended
    assert not out.getvalue().endswith("\n")
    bar.end()
    out.write("covtrack: error: run failed at step 1: ...\n")
    lines = out.getvalue().split("\n")
    assert lines[-2] == "covtrack: error: run failed at step 1: ..."
    assert "1/10 steps" in lines[-3]  # the bar stays, on its own line
    bar.end()  # once only
    assert out.getvalue().endswith("...\n")


def test_ending_a_bar_off_a_terminal_or_after_the_last_step_writes_nothing():
    for stream, steps in ((io.StringIO(), 10), (Tty(), 1)):
        bar = Progress(steps, "steps", stream=stream, clock=Clock())
        bar.update()
        before = stream.getvalue()
        bar.end()
        assert stream.getvalue() == before


def test_on_a_terminal_the_bar_is_redrawn_in_place_over_the_whole_previous_line():
    clock, out = Clock(), Tty()
    bar = Progress(3, "steps", stream=out, clock=clock)
    for dt in (10.0, 90.0, 0.2):  # the median falls from 50000.0 ms to 10000.0 ms: shorter
        clock.t += dt
        bar.update()
    draws = out.getvalue().split("\r")[1:]
    assert len(draws) == 3 and draws[-1].endswith("\n")
    assert "50000.0 ms" in draws[1] and "10000.0 ms" in draws[2]
    assert len(draws[2].rstrip("\n")) == len(draws[1])  # padded: nothing of it remains


def test_a_second_ctrl_c_while_an_interrupted_run_is_reported_is_ignored(tmp_path, monkeypatch,
                                                                         capsys):
    """The report of an interrupted run is printed whole even if SIGINT comes meanwhile (seen
    in CI: a second Ctrl-C 0.15 s after the first cut it with a traceback)."""
    import os
    import signal

    from covtrack.supervisor.output.recorder import RunInterrupted

    def lines_then_ctrl_c(summary, out):
        os.kill(os.getpid(), signal.SIGINT)  # delivered here, between two bytecodes
        return ["the last line"]

    monkeypatch.setattr(report, "end_lines", lines_then_ctrl_c)
    summary = {"outcome": "interrupted", "stopped_at_step": 2, "steps_completed": 2}
    before = signal.getsignal(signal.SIGINT)
    assert report.report_interrupted(RunInterrupted(summary, tmp_path)) == 130
    out, err = capsys.readouterr()
    assert err == "covtrack: run interrupted at step 2\n" and out.endswith("the last line\n")
    assert signal.getsignal(signal.SIGINT) is before  # the caller's handler is back


def test_an_exception_a_ctrl_c_caused_ends_the_run_interrupted_and_others_failed():
    """A Ctrl-C in an extension module's import comes back as ``ImportError("initialization
    failed")`` raised from the KeyboardInterrupt (pybind11's ``raise_from``; seen in CI 1.2 s
    into ``covtrack run``, which then ended "failed", status 1): that run was interrupted."""
    from covtrack.supervisor.output.recorder import run_outcome

    with run_outcome() as end:
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as ctrl_c:
            raise ImportError("initialization failed") from ctrl_c
    assert (end.outcome, end.error) == ("interrupted", "interrupted by the user")
    with run_outcome() as end:
        try:
            raise ValueError("a real fault")
        except ValueError as cause:
            raise ImportError("initialization failed") from cause
    assert end.outcome == "failed" and "initialization failed" in end.error


def test_a_note_on_a_terminal_replaces_the_bar_line_and_the_bar_is_redrawn_below():
    clock, out = Clock(), Tty()
    bar = Progress(10, "steps", stream=out, clock=clock)
    clock.t += 1.0
    bar.update()  # 1/10 drawn, its line open
    bar.note("covtrack: step 1: agent:3 lost")
    head, tail = out.getvalue().rsplit("\n", 1)
    assert head.split("\r")[-1].rstrip() == "covtrack: step 1: agent:3 lost"
    assert len(head.split("\r")[-1]) >= len(head.split("\r")[-2])  # the bar's text blanked
    assert tail.startswith("[###...........................] 1/10 steps")  # drawn again
    clock.t += 1.0
    bar.update()
    assert out.getvalue().split("\r")[-1].startswith("[######........................] 2/10")
    bar.end()
    assert out.getvalue().endswith("\n")


def test_a_note_off_a_terminal_or_with_the_bar_off_is_its_line_alone():
    for enabled in (True, False):
        clock, out = Clock(), io.StringIO()
        bar = Progress(10, "steps", stream=out, clock=clock, enabled=enabled)
        bar.ready(1.0)
        bar.note("covtrack: step 0: target:2 respawned; the step is redone")
        bar.end()
        assert out.getvalue().splitlines()[-1] == (
            "covtrack: step 0: target:2 respawned; the step is redone")


def test_the_outcome_line_counts_lost_respawned_and_dropped_processes_and_outages():
    lost = [{"process": "agent:3", "step": 5, "time": 1.0, "since_start_s": 2.0}]
    assert report.fault_counts({"faults": None}) == ""
    assert report.fault_counts({"faults": {"lost": [], "dropped": [], "outages": []}}) == ""
    assert report.fault_counts({"faults": {"lost": lost, "respawned": lost}}) == (
        "1 lost, 1 respawned, 0 dropped")
    outage = {"cause": "supervisor stalled", "duration_s": 5.25}
    crash = {"cause": "router crashed", "duration_s": None}
    assert report.fault_counts({"faults": {"lost": [], "outages": [outage, crash]}}) == (
        "0 lost, 0 respawned, 0 dropped, 1 outage of the router connection (5.2 s), "
        "router crashed")
