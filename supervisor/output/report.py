"""What ``covtrack run`` and ``resume`` print when a run ends (stdout), from its summary.

    completed: 60 steps -> runs/base-20261213-041500-ab12
    final step 59: covered 12/12, sum d = 12.318 m, H = 24.757 m^4, connected
    plots: runs/base-20261213-041500-ab12/plots/final_layout.png ...
    open the recording: .venv/bin/rerun runs/base-20261213-041500-ab12/recording.rrd

The first line is the outcome; when processes were lost or the router's connection went, it
ends with how many (``completed: 60 steps -> runs/x; faults: 1 lost, 1 respawned, 0
dropped``; ``fault_counts``).  The others appear when there is something to show:
the last recorded step's metrics, the figures written, and a command that opens the Rerun
recording here (the ``rerun`` next to this Python, else the one on PATH).  Plain ASCII, so any
terminal shows it.  ``report_end`` prints it all and gives the exit status;
``report_interrupted`` does so after a Ctrl-C, ignoring any further one while it prints.
"""

from __future__ import annotations

import math
import os
import shlex
import shutil
import signal
import sys
import threading
from pathlib import Path


def _num(v, fmt: str = ".3f") -> str:
    try:
        x = float(v)
    except (TypeError, ValueError):
        return "n/a"
    return "n/a" if not math.isfinite(x) else format(x, fmt)


def final_line(summary: dict) -> str | None:
    """``final step K: covered n/N, sum d = ... m, H = ... m^4, connected`` (``last recorded
    step K`` if the run did not complete; None: no step recorded)."""
    final, n = summary.get("final") or {}, summary.get("steps_completed") or 0
    if not final or not n:
        return None
    targets = (summary.get("params") or {}).get("n_targets")
    covered = f"{int(final['targets_covered'])}" if "targets_covered" in final else "?"
    link = final.get("connected")
    state = "connected" if link in (True, 1) else "NOT connected" if link in (False, 0) else "?"
    which = "final" if summary.get("outcome", "completed") == "completed" else "last recorded"
    return (f"{which} step {n - 1}: covered {covered}/{targets}, "
            f"sum d = {_num(final.get('sum_dist_to_center'))} m, "
            f"H = {_num(final.get('cost_H'))} m^4, {state}")


def fault_counts(summary: dict) -> str:
    """``1 lost, 1 respawned, 0 dropped`` (and ``1 outage (5.2 s)``, ``router crashed``) from
    ``summary["faults"]``; empty if nothing of the kind happened (or a centralised run)."""
    faults = summary.get("faults") or {}
    counts = {k: len(faults.get(k) or ()) for k in ("lost", "respawned", "dropped")}
    outages = faults.get("outages") or []
    if not any(counts.values()) and not outages:
        return ""
    parts = [f"{n} {k}" for k, n in counts.items()]
    waits = [o.get("duration_s") for o in outages if o.get("cause") != "router crashed"]
    if waits:
        took = ", ".join("not back" if t is None else f"{t:.1f} s" for t in waits)
        parts.append(f"{len(waits)} outage{'s' * (len(waits) > 1)} of the router connection "
                     f"({took})")
    if len(waits) < len(outages):
        parts.append("router crashed")
    return ", ".join(parts)


def _shown(path: Path) -> str:
    """``path`` relative to the current directory when it is below it, quoted for a shell."""
    try:
        path = Path(path).resolve().relative_to(Path.cwd().resolve())
    except ValueError:
        pass
    return shlex.quote(str(path))


def rerun_command() -> str:
    """The viewer command: ``rerun`` if that is the one next to this Python, else its path."""
    exe = Path(sys.executable).with_name("rerun")
    if not exe.is_file():
        return "rerun"
    on_path = shutil.which("rerun")
    return "rerun" if on_path and os.path.samefile(on_path, exe) else _shown(exe)


def stdout_gone() -> bool:
    """True if stdout is a pipe whose reader has gone (poll says POLLERR); stdout then points
    at /dev/null, so the interpreter's last flush raises nothing more."""
    import select

    try:
        fd = sys.stdout.fileno()
        poller = select.poll()
        poller.register(fd, select.POLLOUT)
        gone = any(ev & select.POLLERR for _, ev in poller.poll(0))
    except (AttributeError, OSError, ValueError):  # no real file descriptor (a test's capture)
        return False
    if gone:
        os.dup2(os.open(os.devnull, os.O_WRONLY), fd)
    return gone


def end_lines(summary: dict, out: Path) -> list[str]:
    """Every line after the outcome line."""
    out = Path(out)
    lines = [line for line in (final_line(summary),) if line]
    plots = [out / "plots" / p for p in summary.get("plots") or []]
    if plots:
        lines.append("plots: " + " ".join(_shown(p) for p in plots))
    elif (summary.get("outcome") == "interrupted" or summary.get("interrupted")) \
            and summary.get("steps_completed"):
        lines.append(f"plots: not drawn (interrupted); covtrack plot {_shown(out)} draws them")
    rrd = out / "recording.rrd"
    if rrd.is_file() and rrd.stat().st_size > 0:
        lines.append(f"open the recording: {rerun_command()} {_shown(rrd)}"
                     f"   (or: covtrack view {_shown(out)})")
    return lines


def report_interrupted(exc: KeyboardInterrupt) -> int:
    """The report of an interrupted command; a further Ctrl-C meanwhile is ignored (main
    thread), since the run is over and only its last lines would be lost."""
    main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if main_thread else None
    try:
        if hasattr(exc, "summary"):
            return report_end(exc.summary, exc.path)
        print("covtrack: interrupted", file=sys.stderr)
        return 130
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)


def report_end(summary: dict, out: Path) -> int:
    """One line on stderr unless the run completed; on stdout the outcome, the final metrics,
    the plots and the command that opens the recording (``report``); the exit status:
    0 completed, 1 failed or aborted, 130 interrupted (``recorder.EXIT_STATUS``)."""
    from covtrack.supervisor.output.recorder import EXIT_STATUS

    outcome, at = summary["outcome"], summary.get("stopped_at_step")
    where = f" at step {at}" if at is not None else ""
    if outcome == "interrupted":
        print(f"covtrack: run interrupted{where}", file=sys.stderr)
    elif outcome == "completed" and summary.get("interrupted"):
        left = ("" if summary.get("plots") or not summary.get("steps_completed") else
                f"; plots not drawn: covtrack plot {_shown(out)}")
        print(f"covtrack: run interrupted after its last step (every step is written){left}",
              file=sys.stderr)
        outcome = "interrupted"  # its exit status
    elif outcome != "completed":
        print(f"covtrack: error: run {outcome}{where}: {summary.get('error')}", file=sys.stderr)
    faults = fault_counts(summary)
    print(f"{summary['outcome']}: {summary['steps_completed']} steps -> {out}"
          + (f"; faults: {faults}" if faults else ""))
    for line in end_lines(summary, out):
        print(line)
    return EXIT_STATUS.get(outcome, 1)
