"""What the supervisor does with every completed step, in both modes: metrics, the run directory,
the Rerun recording, and at the end the plots and ``summary.json``.

The recording needs rerun-sdk and the plots matplotlib, both of the ``supervisor`` extra; a robot
host installs only the base package.  There a run still works: without rerun-sdk the default
(``rerun=None``: a file recording if it can be made) records nothing, without matplotlib no plots
are drawn, and one line on stderr says so and which extra to install.  A recording asked for by
name (``rerun="file"``, ``"serve"``, ...) without rerun-sdk is an error (``RecordingUnavailable``,
a ``ValueError``, raised before the run directory is made; ``supervisor.output.extras``).

How a run ends (``run_outcome``, ``Recorder.finish``): ``completed``; ``aborted`` (the barrier
ended the run with an error: a process lost for good, a step failed ``max_attempts`` times, a
child exited); ``failed`` (an exception in the supervisor: the disk full, the router gone, a
bug); ``interrupted`` (Ctrl-C, SIGTERM).  Every one writes summary.json with ``error`` (one
line) and ``stopped_at_step``; ``EXIT_STATUS`` is the command line's exit status for each.
"""

from __future__ import annotations

import re
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from covtrack.common.centralized import step_rect
from covtrack.common.control.lloyd import Params
from covtrack.common.metrics import View, evaluate
from covtrack.common.scenario.schema import Scenario
from covtrack.supervisor.output.divergence import Divergence
from covtrack.supervisor.output.extras import missing_line, outputs
from covtrack.supervisor.output.interrupts import caused_by_ctrl_c
from covtrack.supervisor.output.interrupts import interrupts_deferred as _interrupts_deferred
from covtrack.supervisor.output.rundir import (
    RunDir,
    RunLock,
    RunWriteError,
    metric_columns,
    read_metrics,
    read_steps,
    summary_params,
)
from covtrack.supervisor.output.tidy import position_lines, typed

OUTCOMES = ("completed", "aborted", "failed", "interrupted")
EXIT_STATUS = {"completed": 0, "aborted": 1, "failed": 1, "interrupted": 130}
INTERRUPTED = "interrupted by the user"


def describe(exc: BaseException) -> str:
    """One line for an exception: its message and its type (a RunWriteError says it all)."""
    text = " | ".join(line.strip() for line in str(exc).splitlines() if line.strip())
    text = re.sub(r" at /\S+?\.rs:\d+\.?", "", text)  # Zenoh's Rust source locations
    if isinstance(exc, RunWriteError):
        return text
    return f"{text} ({type(exc).__name__})" if text else type(exc).__name__


class RunInterrupted(KeyboardInterrupt):
    """Ctrl-C (or SIGTERM) ended a run whose summary.json is written: ``summary``, ``path``."""

    def __init__(self, summary: dict, path: Path):
        super().__init__(INTERRUPTED)
        self.summary, self.path = summary, Path(path)

    def __reduce__(self):  # a sweep's worker process sends it back whole
        return (RunInterrupted, (self.summary, self.path))


class Ending:
    """How a run ended: ``outcome`` (one of OUTCOMES) and ``error`` (None if completed)."""

    def __init__(self) -> None:
        self.outcome, self.error = "completed", None

    def abort(self, error: str) -> None:
        self.outcome, self.error = "aborted", error

    def interrupted(self, summary: dict, path: Path) -> None:
        """Raise RunInterrupted if the run was interrupted (after its summary was written),
        its last step included (``summary["interrupted"]``, outcome completed)."""
        if self.outcome == "interrupted" or summary.get("interrupted"):
            raise RunInterrupted(summary, path)


@contextmanager
def run_outcome() -> Iterator[Ending]:
    """``with run_outcome() as end: <the run>``: an exception ends the run ``failed`` with
    its one line, Ctrl-C ``interrupted``; neither goes further (write the summary, then
    ``end.interrupted(...)`` lets Ctrl-C go on)."""
    end = Ending()
    try:
        yield end
    except KeyboardInterrupt:
        end.outcome, end.error = "interrupted", INTERRUPTED
    except Exception as exc:
        if caused_by_ctrl_c(exc):  # a Ctrl-C that came back as another exception
            end.outcome, end.error = "interrupted", INTERRUPTED
        else:
            end.outcome, end.error = "failed", describe(exc)


def metrics_for(params: Params, record: dict) -> dict[str, float]:
    """The registered metrics of one step record (positions p(k), targets o(k), Q(k)).

    Q(k) is the true one, from every agent and target of the record (the service model's
    ``rect``), in both information models: the metrics judge the world, not what the robots
    knew (in the network model the record's ``rect`` may miss unheard targets).
    """
    positions = {a["id"]: tuple(a["pos"]) for a in record["agents"]}
    targets = [tuple(t["pos"]) for t in record["targets"]]
    rect = step_rect(params, positions, targets)[0] if positions else None
    region = rect if rect is not None else params.area
    view = View(
        positions=positions,
        targets=targets,
        region=region,
        sensing_radius=params.sensing_radius,
        comm_radius=params.comm_radius,
        method=params.method,
        sigma2=params.sigma2,
        tree_edges=tuple(tuple(e) for e in record["mst_edges"]),
        **{key: sum(a[key] for a in record["agents"]) if params.channel else None
           for key in ("beacons_missing", "beacons_stale")},
    )
    return evaluate(view)


class Recorder:
    def __init__(self, path: Path, sc: Scenario, params: Params, mode: str, *,
                 rerun: str | None = None, rerun_url: str | None = None, resume: bool = False,
                 lock: RunLock | None = None, warnings: tuple[str, ...] = (),
                 plots: bool = True):
        """``rerun``: None (the default: a file recording if rerun-sdk is installed), "file",
        "serve", "spawn", "connect" or "off" (``supervisor.output.rerun_sink``).  ``lock``:
        the run directory's lock if the caller took it already (``covtrack resume``).
        ``warnings``: lines known before the run (``supervisor.run.noops``), first in
        summary.json ``warnings``; ``plots=False``: no figures at the end (as
        ``COVTRACK_PLOTS=off``)."""
        self.path, self.sc, self.params, self.mode = Path(path), sc, params, mode
        self.notes = list(warnings)
        sink_class, plotter, self.missing = outputs(rerun)
        plotter = plotter if plots else None
        self.run = RunDir(self.path, sc, resume=resume, lock=lock,
                         columns=metric_columns(mode))
        self.params_summary = summary_params(sc, params)
        self.records: list[dict] = read_steps(self.path) if resume else []
        self.rows: list[dict] = read_metrics(self.path) if resume else []
        self.t0 = time.perf_counter()
        self.divergence = Divergence(sc)
        self.sink = (_NoSink() if sink_class is None else
                     sink_class(self.params_summary, mode=rerun or "file",
                                path=self.path / "recording.rrd", connect_url=rerun_url))
        self._plotter = plotter
        if resume:  # positions.csv again from the complete records (cut, or never written)
            self.run.rewrite_positions("".join(position_lines(r, self.params_summary)
                                               for r in self.records))
        for record, row in zip(self.records, self.rows, strict=False):  # a resumed run
            self.sink.log_step(record, row)

    def step(self, record: dict, extra: dict, t0: float, t_end: float | None = None) -> dict:
        """Write one completed step.  ``step_wall_ms`` = ``t_end - t0`` (perf_counter() when
        the step began and when its last result came; ``t_end`` defaults to now).  The metrics,
        the file and the Rerun writes are not part of it."""
        t_end = time.perf_counter() if t_end is None else t_end
        row = {"step": record["step"], **metrics_for(self.params, record),
               "divergence_m": self.divergence(record), **extra,
               "boundary_agents": sum(a["boundary"] for a in record["agents"])}
        row["step_wall_ms"] = (t_end - t0) * 1e3
        row = typed(row)  # counts as integers, connected as a boolean
        positions = position_lines(record, self.params_summary)
        with _interrupts_deferred():  # a Ctrl-C now lands after the step is on disk, counted
            self.run.append(record, row, positions)  # and handed to the recording (which may
            self.records.append(record)  # send the rows of many steps now: not half of them)
            self.rows.append(row)
            self.sink.log_step(record, row)
        return row

    def finish(self, outcome: str, extra: dict | None = None, *,
               error: str | None = None, interrupted: bool = False) -> dict:
        """Close the recording, draw the plots, write summary.json; return the summary.

        An interrupted run draws no plots (they take seconds; a Ctrl-C asks to stop now): a
        warning says how to draw them.  A run whose every step is recorded stays ``completed``
        when a Ctrl-C came after its last step (``interrupted`` True, or ``outcome``
        "interrupted") or comes while this closes it: ``summary["interrupted"]`` is then true
        and what was left undone is named in ``warnings`` (``covtrack plot RUN``).

        A plot or recording that cannot be finished is a warning, not a lost summary.  If
        summary.json itself cannot be written, RunWriteError says so and how the run ended.
        """
        if outcome == "interrupted" and len(self.rows) >= self.sc.run.steps:
            outcome, error, interrupted = "completed", None, True  # every step is on disk
        interrupted = interrupted or outcome == "interrupted"
        warnings = self._warnings()
        try:
            self._log_end(outcome, error, (extra or {}).get("faults") or {})
            _finish_quietly(self.sink.close, "the Rerun recording", warnings)
        except KeyboardInterrupt:
            interrupted = True
            warnings.append("the Rerun recording not closed (interrupted): it holds the steps "
                            "sent so far; steps.jsonl holds every step")
        plots, stopped = self._plots(interrupted, warnings)
        interrupted = interrupted or stopped
        last = self.rows[-1] if self.rows else {}
        summary = {
            "mode": self.mode, "outcome": outcome, "error": error,
            "stopped_at_step": None if outcome == "completed" else self._next_step(),
            "params": self.params_summary,
            "faults": None, "steps_completed": len(self.rows),
            "wall_time_s": time.perf_counter() - self.t0,
            "final": {k: v for k, v in last.items() if k != "step"},
            "totals": _totals(self.rows), "plots": [p.name for p in plots or []],
            "warnings": warnings, **(extra or {}), "interrupted": interrupted,
        }
        try:
            with _interrupts_deferred():  # a Ctrl-C now lands once summary.json is whole
                self.run.finish(summary)
        except RunWriteError as exc:
            how = f"the run {outcome}" + (f": {error}" if error else "")
            raise RunWriteError(f"{exc} ({how})") from exc
        return summary

    def _plots(self, interrupted: bool, warnings: list[str]) -> tuple[list, bool]:
        """The plots drawn, and whether a Ctrl-C stopped them (then a warning says so)."""
        if self._plotter is None or not self.records:
            return [], False
        skipped = f"plots not drawn (interrupted): covtrack plot {self.path}"
        if interrupted:
            warnings.append(skipped)
            return [], False
        try:
            return _finish_quietly(lambda: self._plotter(
                self.path, self.records, self.rows, self.params_summary), "plots",
                warnings) or [], False
        except KeyboardInterrupt:
            warnings.append(skipped)
            return [], True

    def _log_end(self, outcome: str, error: str | None, faults: dict) -> None:
        """Text events of the recording known only now: each process the run went on without
        (policy drop, at its step) and, unless it completed, how the run ended."""
        for d in faults.get("dropped") or []:
            self.sink.log_event(int(d["step"]), "WARN", f"{d['process']} dropped: the run goes "
                                "on without it (policy drop)", kind="faults")
        if outcome != "completed":
            level = "WARN" if outcome == "interrupted" else "ERROR"
            self.sink.log_event(self._next_step(), level, f"run {outcome} at step "
                                f"{self._next_step()}: {error}", kind="run")

    def _next_step(self) -> int:
        """The step under way when the run stopped: the one after the last recorded."""
        return self.records[-1]["step"] + 1 if self.records else 0

    def _warnings(self) -> list[str]:
        return self.notes + ((["sensing radius reduced to r/2 = "
                  f"{self.params.sensing_radius} m (r < 2s)"] if self.params.sensing_reduced
                 else []) + ([missing_line(self.missing)] if self.missing else []))


def _finish_quietly(fn, what: str, warnings: list[str]):
    """``fn()``, or None with a warning if it raised (a full disk must not lose the summary)."""
    try:
        return fn()
    except Exception as exc:
        warnings.append(f"{what} not written: {describe(exc)}")
        return None


def _totals(rows: list[dict]) -> dict:
    keys = [k for k in (rows[0] if rows else {}) if k.startswith("msgs_") or k == "rects_sent"]
    return {k: sum(int(r.get(k, 0)) for r in rows) for k in keys}


class _NoSink:
    """``rerun="off"`` (or no rerun-sdk): nothing is recorded, and rerun is never imported."""

    def log_step(self, record: dict, row: dict) -> None:
        pass

    def log_event(self, step: int, level: str, text: str, *, kind: str = "supervisor") -> None:
        pass

    def close(self) -> None:
        pass
