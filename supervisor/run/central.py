"""The centralised simulator runner: ``covtrack run SCENARIO --centralized``.

Every way the run ends is written to summary.json (``supervisor.output.recorder.run_outcome``):
``completed``; ``failed`` with the exception's one line if a step raises (an overflow, the disk
full); ``interrupted`` on Ctrl-C, which then goes on as ``RunInterrupted``.  What the scenario or
the options ask for that a centralised run does not do is one warning line each, on stderr and
in summary.json ``warnings`` (``supervisor.run.noops``).
"""

from __future__ import annotations

import time
from pathlib import Path

from covtrack.common.centralized import initial_state, simulate_step
from covtrack.common.control.lloyd import Params
from covtrack.common.scenario.schema import Scenario
from covtrack.supervisor.output.progress import Progress
from covtrack.supervisor.output.recorder import Recorder, run_outcome
from covtrack.supervisor.run.noops import announce, centralized_noops
from covtrack.supervisor.run.options import RunOptions


def run_centralized(sc: Scenario, out: Path, options: RunOptions | None = None,
                    **fields) -> dict:
    """Run every step in this process; write the run directory ``out``; return the summary
    (``outcome`` "completed" or "failed"; Ctrl-C raises RunInterrupted once it is written).
    ``options`` (``fields``: any of its fields as keywords): ``rerun``, ``rerun_url``,
    ``progress``, ``plots`` and ``ros2`` (mirror every step on ROS 2, ``supervisor.ros2.mirror``)
    are read, the distributed fields are not."""
    opts = RunOptions.of(options, **fields)
    params = Params.from_scenario(sc)
    noops = centralized_noops(sc, opts)
    announce(noops)
    rec = Recorder(out, sc, params, "centralized", rerun=opts.rerun, rerun_url=opts.rerun_url,
                   warnings=tuple(noops), plots=opts.plots)
    bar = Progress(sc.run.steps, "steps", enabled=opts.progress)
    with run_outcome() as end:
        try:
            if opts.ros2:
                from covtrack.supervisor.ros2.mirror import attach

                attach(rec, sc)
            state = initial_state(sc)
            for _ in range(sc.run.steps):
                t0 = time.perf_counter()
                record, state = simulate_step(sc, params, state)
                rec.step(record, {}, t0)
                bar.update()
        finally:
            bar.end()  # an error message starts on a line of its own
    summary = rec.finish(end.outcome, error=end.error)
    end.interrupted(summary, out)
    return summary
