"""A real ``dask.distributed`` cluster for the tests: ``dask scheduler`` and ``dask worker``
processes on 127.0.0.1 (every listener there: the scheduler's and the workers' HTTP servers on
``127.0.0.1:0``, workers and nannies with ``--host 127.0.0.1``), stopped by pid.

``faults_preload``: the path of a worker preload (``tests/support/dask_faults.py``) that makes
the cases of chosen sensing radii fail (``RAISE_AT``: the case raises) or kill their worker
(``CRASH_AT``: ``os._exit``), on every attempt.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

FAULTS = Path(__file__).with_name("dask_faults.py")
OTHER_VERSION = Path(__file__).with_name("dask_other_version.py")
ROOT = Path(__file__).resolve().parents[2]


@dataclass
class Cluster:
    address: str
    procs: list[subprocess.Popen] = field(default_factory=list)

    def client(self):
        from distributed import Client

        return Client(self.address, timeout=30)

    def worker_pids(self) -> dict[str, int]:
        """Each worker's address and the pid of its process (the nanny's child)."""
        with self.client() as c:
            return c.run(os.getpid)

    def wait_for_workers(self, n: int, timeout: float = 90) -> None:
        with self.client() as c:
            c.wait_for_workers(n, timeout=timeout)

    def stop(self) -> None:
        for p in reversed(self.procs):  # workers first, then the scheduler
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)  # its own session: the nanny and its worker
        deadline = time.monotonic() + 20
        for p in self.procs:
            try:
                p.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(timeout=10)


def _start(args: list[str], log: Path, env: dict) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "dask", *args], cwd=ROOT, env=env,
                            stdout=open(log, "wb"), stderr=subprocess.STDOUT,
                            start_new_session=True)


def start_cluster(tmp: Path, workers: int = 2, *, preload: Path | None = None,
                  allowed_failures: int | None = None) -> Cluster:
    """A scheduler and ``workers`` one-thread workers (with nannies), all on 127.0.0.1."""
    env = {**os.environ, "COVTRACK_PLOTS": "off"}
    if allowed_failures is not None:
        env["DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES"] = str(allowed_failures)
    info = tmp / "scheduler.json"
    cluster = Cluster("")
    try:
        cluster.procs.append(_start(["scheduler", "--host", "127.0.0.1", "--port", "0",
                                     "--dashboard-address", "127.0.0.1:0",
                                     "--scheduler-file", str(info)], tmp / "scheduler.log", env))
        deadline = time.monotonic() + 60
        while not info.exists() or not info.read_text().strip():
            if time.monotonic() > deadline or cluster.procs[0].poll() is not None:
                raise RuntimeError(f"no scheduler: {(tmp / 'scheduler.log').read_text()}")
            time.sleep(0.1)
        time.sleep(0.2)  # the file is written whole
        cluster.address = json.loads(info.read_text())["address"]
        extra = ["--preload", str(preload)] if preload else []
        for n in range(workers):
            cluster.procs.append(_start(
                ["worker", cluster.address, "--host", "127.0.0.1", "--nthreads", "1",
                 "--dashboard-address", "127.0.0.1:0", "--death-timeout", "60", *extra],
                tmp / f"worker{n}.log", env))
        cluster.wait_for_workers(workers)
    except BaseException:
        cluster.stop()
        raise
    return cluster
