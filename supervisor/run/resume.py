"""``covtrack resume RUN_DIR``: continue a distributed run whose supervisor died.

The run directory is append-only and flushed every step, so it holds every completed step. A torn
last line (the supervisor died while writing) is cut off, ``metrics.csv`` is cut to the same steps,
``positions.csv`` is written again from those steps (by the resumed ``Recorder``; this also makes it
for a run directory written before the file existed), and the run goes on from the first missing
step with fresh processes: each agent starts where the last complete record left it (``goal`` =
p_i(k+1), and its heading), targets need no state (their trajectory is a function of k).

The run directory's lock (``supervisor.output.rundir.RunLock``) is taken before anything is cut:
a run that is still going (its supervisor holds the lock) is refused with ``RunDirBusy`` and
left as it was, byte for byte.
"""

from __future__ import annotations

import csv
from pathlib import Path

from covtrack.common.scenario.schema import ScenarioError, load
from covtrack.runtime.lowlatency import cpu_latency_request
from covtrack.supervisor.output.rundir import RunLock, read_steps
from covtrack.supervisor.run.launch import run_distributed


def truncate_to_complete(run_dir: Path) -> list[dict]:
    """Make steps.jsonl and metrics.csv hold the same complete steps; return the records.
    The caller holds the run directory's lock."""
    records = read_steps(run_dir)
    lines = (run_dir / "steps.jsonl").read_text().splitlines(keepends=True)
    (run_dir / "steps.jsonl").write_text("".join(lines[:len(records)]))
    rows_path = run_dir / "metrics.csv"
    if rows_path.exists():
        with open(rows_path, newline="") as f:
            rows = list(csv.reader(f))
        with open(rows_path, "w", newline="") as f:
            csv.writer(f).writerows(rows[:1 + len(records)])
    return records


def resume(run_dir: Path, *, rerun: str | None = None, progress: bool = True,
           low_latency: bool | str = False) -> dict:
    with cpu_latency_request(low_latency) as held:  # fails before the run directory is touched
        return _resume(Path(run_dir), rerun, progress, held)


def _resume(run_dir: Path, rerun: str, progress: bool, low_latency: bool) -> dict:
    sc = load(run_dir / "scenario.toml")  # FileNotFoundError if it is no run directory
    lock = RunLock(run_dir)  # RunDirBusy if another writer has it: nothing is touched then
    try:
        records = truncate_to_complete(run_dir)
        if not records:
            raise ScenarioError(f"{run_dir}: no complete step to resume from")
        last = records[-1]
        if last["step"] + 1 >= sc.run.steps:
            raise ScenarioError(f"{run_dir}: already complete ({last['step'] + 1} steps)")
    except BaseException:
        lock.release()
        raise
    positions = {a["id"]: tuple(a["goal"]) for a in last["agents"]}
    headings = {a["id"]: a.get("heading", 0.0) for a in last["agents"]}
    return run_distributed(sc, run_dir, run_dir.name, rerun=rerun, progress=progress,
                           resume_from=(last["step"] + 1, positions, headings),
                           low_latency=low_latency, lock=lock)
