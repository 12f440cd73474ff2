"""Who runs a sweep's cases (``supervisor.study.sweep``): the executors and the client's loop.

- ``LocalExecutor``: this process, one case after the other (``--workers 1``, ``--distributed``),
  or a pool of ``spawn``-ed worker processes that write their run directories themselves;
- ``sweep_dask.DaskExecutor`` (``--dask``): a ``dask.distributed`` cluster whose workers run
  each case in a temporary folder and send every file of its run directory back.

``run_jobs`` is the client's side for both: it writes what comes back, records every finished
case in the ledger (``sweep_ledger``) and draws the progress bar (cases done / total, failures,
elapsed time, ETA).  A case that raises is a failed case (its error line kept), never the end
of the sweep; Ctrl-C or a lost executor stops the sweep with every finished case recorded, and
``covtrack sweep --resume`` continues it.
"""

from __future__ import annotations

import contextlib
import os
import socket
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from covtrack.common.scenario.schema import Scenario
from covtrack.supervisor.study.sweep_cases import Case
from covtrack.supervisor.study.sweep_ledger import Ledger


class SweepStopped(Exception):
    """The sweep stopped before every case finished (its executor was lost, or Ctrl-C: then
    ``interrupted``); every case that finished is in the ledger."""

    def __init__(self, out: Path, done: int, total: int, reason: str, interrupted: bool = False):
        self.out, self.done, self.total, self.interrupted = Path(out), done, total, interrupted
        super().__init__(f"{reason}; {done}/{total} cases finished, recorded in "
                         f"{Path(out) / 'sweep_ledger.jsonl'}: covtrack sweep --resume {out} "
                         "continues")


@dataclass(frozen=True)
class Job:
    """One case to run: where its run directory goes and how it runs."""

    index: int
    case: Case
    run_dir: Path
    distributed: bool

    @property
    def run_id(self) -> str:
        return self.case.scenario.run.name


def run_case(sc: Scenario, out: Path, distributed: bool, run_id: str) -> dict:
    """One case, centralised or as real processes (a top-level function: workers pickle it).
    A case that raises comes back ``failed`` with the exception's one line."""
    from covtrack.supervisor.output.recorder import describe

    try:
        if distributed:
            from covtrack.supervisor.run.launch import run_distributed

            summary = run_distributed(sc, out, run_id, rerun="off", progress=False)
        else:
            from covtrack.supervisor.run.central import run_centralized

            summary = run_centralized(sc, out, rerun="off", progress=False)
    except Exception as exc:  # the case's failure, not the sweep's
        return {"outcome": "failed", "wall_time_s": None, "error": describe(exc)}
    return {"outcome": summary["outcome"], "wall_time_s": summary["wall_time_s"],
            "error": summary.get("error")}


def _local_case(sc: Scenario, out: Path, distributed: bool, run_id: str) -> dict:
    return {**run_case(sc, out, distributed, run_id),
            "worker": f"{socket.gethostname()} pid {os.getpid()}", "attempts": 1}


def _pool_case(sc: Scenario, out: Path, distributed: bool, run_id: str) -> dict:
    """``_local_case`` in a pool process: a Ctrl-C that reached it (the terminal's process
    group) ends the process once the case's summary is written, so that it starts no queued
    case; the pool, broken, stops its other processes, and the client stops the sweep."""
    try:
        return _local_case(sc, out, distributed, run_id)
    except KeyboardInterrupt:
        os._exit(130)


class LocalExecutor:
    """This process (``workers`` = 1) or a pool of ``workers`` spawned processes."""

    name = "local"

    def __init__(self, workers: int):
        self.workers = workers

    def describe(self) -> dict:
        return {"executor": self.name, "workers": self.workers}

    def run(self, jobs: list[Job]) -> Iterator[tuple[Job, dict]]:
        if self.workers <= 1:
            for job in jobs:
                yield job, _local_case(job.case.scenario, job.run_dir, job.distributed,
                                       job.run_id)
            return
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor, as_completed
        from concurrent.futures.process import BrokenProcessPool

        ctx = multiprocessing.get_context("spawn")
        pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=ctx)
        try:
            futures = {pool.submit(_pool_case, j.case.scenario, j.run_dir, j.distributed,
                                   j.run_id): j for j in jobs}
            for fut in as_completed(futures):
                try:
                    result = fut.result()
                except BrokenProcessPool as exc:
                    raise ExecutorLost(f"a worker process of the local pool died ({exc})") \
                        from None
                yield futures[fut], result
        except KeyboardInterrupt:
            _stop_workers(pool)
            raise
        finally:
            pool.shutdown(wait=True, cancel_futures=True)

    def close(self) -> None:
        pass


def _stop_workers(pool, grace_s: float = 1.0) -> None:
    """A Ctrl-C: each worker is interrupted as well (its case's summary says so), and killed
    if it is not gone within ``grace_s``; the cases not started are cancelled."""
    import os
    import signal
    import time

    procs = list(getattr(pool, "_processes", {}).values())
    for proc in procs:
        with contextlib.suppress(OSError):
            os.kill(proc.pid, signal.SIGINT)
    deadline = time.monotonic() + grace_s
    for proc in procs:
        proc.join(max(0.0, deadline - time.monotonic()))
        if proc.is_alive():
            proc.kill()
            proc.join(1.0)


class ExecutorLost(Exception):
    """The executor cannot run the remaining cases (a local pool broken, a scheduler lost)."""


def write_files(run_dir: Path, files: dict[str, bytes | None]) -> None:
    """A run directory sent back by a remote worker (None: a folder), written here."""
    run_dir.mkdir(parents=True, exist_ok=True)
    for rel, data in sorted(files.items()):
        path = run_dir / rel
        if data is None:
            path.mkdir(parents=True, exist_ok=True)
        else:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(data)


def ledger_entry(job: Job, result: dict, executor: str) -> dict:
    return {"case": job.case.slug, "outcome": result["outcome"], "error": result["error"],
            "attempts": result.get("attempts", 1), "executor": executor,
            "worker": result.get("worker"), "wall_time_s": result.get("wall_time_s")}


def _finished(ledger: Ledger) -> int:
    """The cases on disk in the ledger (a Ctrl-C may land between its write and its count)."""
    return len(Ledger.read(ledger.path.parent).done)


def run_jobs(executor, jobs: list[Job], ledger: Ledger, out: Path, *, total: int,
             progress: bool) -> None:
    """Run ``jobs`` on ``executor``; write and record each finished case as it comes.

    The bar counts the cases of this run (a resumed sweep: those left); ``total`` is the
    sweep's (the message of ``SweepStopped``)."""
    from covtrack.supervisor.output.progress import Progress

    bar = Progress(len(jobs), "cases", enabled=progress)
    failed = 0
    try:
        for job, result in executor.run(jobs):
            files = result.pop("files", None)
            if files:  # a remote worker's run directory (the local pool wrote its own)
                write_files(job.run_dir, files)
            ledger.record(ledger_entry(job, result, executor.name))
            failed += result["outcome"] != "completed"
            bar.update(note=f"{failed} failed" if failed else "")
    except KeyboardInterrupt:
        bar.end()
        raise SweepStopped(out, _finished(ledger), total, "interrupted",
                           interrupted=True) from None
    except ExecutorLost as exc:
        bar.end()
        raise SweepStopped(out, _finished(ledger), total, str(exc)) from None
    finally:
        bar.end()
