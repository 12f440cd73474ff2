"""A sweep's cases on a ``dask.distributed`` cluster: ``covtrack sweep SPEC --dask ADDRESS``.

``connect`` reaches the scheduler (``tcp://HOST:8786``, a ``distributed.Client``, or ``local``:
a ``LocalCluster`` of worker processes on 127.0.0.1), waits for a worker and checks that every
worker runs this covtrack (``identity``: the version and a SHA-256 of its Python sources; and
the same numpy and scipy), all before the sweep folder is touched; a failure is one
``DaskUnavailable`` line naming the address.  ``DaskExecutor.run`` submits one task per case.
A task (``run_remote``) carries the case's scenario text, runs the case in a temporary folder
of the worker (centralised, or with ``--distributed`` as real processes started on that
worker) and returns the run's outcome and every file of its run directory; the client writes
them (``sweep_exec.run_jobs``).  No shared filesystem is assumed.

A case whose worker dies is run again by the scheduler on another worker, up to its
``allowed-failures`` times (``RETRIES_LOCAL`` = 2 on ``--dask local``; Dask's default 3 on a
scheduler started by hand); then it fails ("its worker died in each of N attempts", N =
allowed-failures + 1).  Each attempt logs an event at its start, which the client counts
(``attempts`` in ``sweep.json``).  The dask and distributed packages (``pip install
'covtrack[dask]'``) are imported only here, and this module only with ``--dask``.
"""

from __future__ import annotations

import hashlib
import re
import socket
import tempfile
import threading
import tomllib
import uuid
from collections import Counter
from collections.abc import Iterator
from functools import cache
from pathlib import Path

from covtrack.common.scenario.schema import dumps, from_dict
from covtrack.supervisor.study.sweep_exec import ExecutorLost, Job, run_case

CONNECT_TIMEOUT_S = 10.0  # for the scheduler to answer
WORKERS_TIMEOUT_S = 60.0  # for a first worker to join it
RETRIES_LOCAL = 2  # --dask local: a case whose worker died runs at most 1 + 2 times
ADDRESS = re.compile(r"(?:[a-z]+://)?[^\s/:]+(?::\d+)?")
EXTRA = "pip install 'covtrack[dask]'"


class DaskUnavailable(ConnectionError):
    """The cluster cannot run the sweep (unreachable, no worker, another covtrack)."""


@cache
def identity() -> dict:
    """This process's covtrack (its version and the SHA-256 of its Python sources) and the
    numpy and scipy that compute the results: a worker must have the same to give the same
    results bit for bit."""
    import importlib.metadata
    import pkgutil

    import numpy
    import scipy

    import covtrack

    h = hashlib.sha256()
    for mod in sorted(pkgutil.walk_packages(covtrack.__path__, "covtrack."),
                      key=lambda m: m.name):
        base = Path(mod.module_finder.path) / mod.name.rsplit(".", 1)[-1]
        path = base / "__init__.py" if mod.ispkg else base.with_suffix(".py")
        h.update(mod.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return {"version": importlib.metadata.version("covtrack"), "sources": h.hexdigest(),
            "numpy": numpy.__version__, "scipy": scipy.__version__}


def _describe(ident: dict) -> str:
    return (f"covtrack {ident.get('version')} (sources {str(ident.get('sources'))[:12]}) "
            f"with numpy {ident.get('numpy')}, scipy {ident.get('scipy')}")


def _check_address(address: str) -> None:
    if not ADDRESS.fullmatch(address):
        raise DaskUnavailable(f"--dask {address!r}: expected a scheduler address like "
                              "tcp://HOST:8786, or local")


def _local_cluster(workers: int):
    """A LocalCluster on 127.0.0.1 whose worker processes ignore SIGINT: a Ctrl-C in the
    terminal reaches the whole process group, and the client alone stops the sweep (and the
    cluster) instead of every worker printing its KeyboardInterrupt."""
    import logging
    import signal

    import dask
    from distributed import LocalCluster

    main = threading.current_thread() is threading.main_thread()
    old = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
    try:  # a spawned interpreter keeps an ignored SIGINT ignored
        with dask.config.set({"distributed.scheduler.allowed-failures": RETRIES_LOCAL,
                              "distributed.worker.profile.enabled": False}):
            return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                host="127.0.0.1", scheduler_port=0,
                                dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR)
    finally:
        if main:
            signal.signal(signal.SIGINT, old)


def _no_profiler(dask_worker=None) -> bool:
    """Stop a worker's statistical profiler (it samples the running task's stack every 10 ms:
    +30-45 % on a case that draws its figures; docs/studies.md, "Benchmark"); True if it ran."""
    stopped = False
    for name in ("profile", "profile-cycle"):
        callback = dask_worker.periodic_callbacks.get(name)
        if callback is not None:
            callback.stop()
            stopped = True
    return stopped


def _allowed_failures(dask_scheduler=None) -> int:
    return dask_scheduler.allowed_failures


def connect(address, workers: int | None = None) -> DaskExecutor:
    """The executor on ``address`` ("local", "tcp://HOST:PORT" or a ``distributed.Client``),
    checked; ``DaskUnavailable`` (one line naming the address) if it cannot run the sweep."""
    try:
        from distributed import Client
    except ImportError:
        raise DaskUnavailable(f"--dask: needs the dask and distributed packages: {EXTRA}") \
            from None
    cluster = None
    if isinstance(address, Client):
        client, owned, name = address, False, str(address.scheduler.address)
    elif address == "local":
        cluster = _local_cluster(workers or 1)
        client, owned, name = Client(cluster), True, cluster.scheduler_address
    else:
        _check_address(address)
        name = address
        try:
            client, owned = Client(address, timeout=CONNECT_TIMEOUT_S), True
        except (OSError, TimeoutError) as exc:
            raise DaskUnavailable(f"--dask {address}: no Dask scheduler answered within "
                                  f"{CONNECT_TIMEOUT_S:g} s ({_line(exc)})") from None
    ex = DaskExecutor(client, name, cluster, owned)
    try:
        ex.check()
    except BaseException:
        ex.close()
        raise
    return ex


def _line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def run_remote(payload: dict) -> dict:
    """One case on a worker (the task): its outcome and its run directory's files."""
    from distributed import get_worker

    worker = get_worker()
    worker.log_event(payload["topic"], {"case": payload["case"]})
    mine = identity()
    if mine != payload["identity"]:
        return {"outcome": "failed", "wall_time_s": None, "files": {},
                "worker": worker.address, "error": f"worker {worker.address} runs "
                f"{_describe(mine)}, the client {_describe(payload['identity'])}"}
    sc = from_dict(tomllib.loads(payload["scenario"]), payload["source"])
    with tempfile.TemporaryDirectory(prefix="covtrack-case-") as tmp:
        run_dir = Path(tmp) / payload["case"]  # the name it has in the sweep folder
        result = run_case(sc, run_dir, payload["distributed"], sc.run.name)
        files = {p.relative_to(run_dir).as_posix(): p.read_bytes() if p.is_file() else None
                 for p in sorted(run_dir.rglob("*")) if p.name != ".lock"}
    return {**result, "files": files, "worker": f"{worker.address} ({socket.gethostname()})"}


class DaskExecutor:
    """The cases as tasks of a ``distributed.Client``."""

    name = "dask"

    def __init__(self, client, address: str, cluster=None, owned: bool = True):
        import logging

        self.client, self.address, self.cluster, self.owned = client, address, cluster, owned
        self.retries: int | None = None
        self.workers: list[str] = []
        # a lost scheduler is one line of ours (ExecutorLost), not the client's traceback
        self._log = logging.getLogger("distributed.client")
        self._level = self._log.level
        self._log.setLevel(logging.CRITICAL)

    def check(self) -> None:
        """A worker is there, and every worker runs this covtrack."""
        try:
            self.client.wait_for_workers(1, timeout=WORKERS_TIMEOUT_S)
        except TimeoutError:
            raise DaskUnavailable(f"--dask {self.address}: no worker joined the scheduler "
                                  f"within {WORKERS_TIMEOUT_S:g} s") from None
        mine = identity()
        try:
            theirs = self.client.run(identity)
        except Exception as exc:  # a worker without covtrack cannot unpickle the function
            raise DaskUnavailable(f"--dask {self.address}: a worker cannot run covtrack "
                                  f"({_line(exc)}): install it on every worker") from None
        for addr, ident in sorted(theirs.items()):
            if ident != mine:
                raise DaskUnavailable(f"--dask {self.address}: worker {addr} runs "
                                      f"{_describe(ident)}, this client {_describe(mine)}: "
                                      "install the same covtrack on every worker")
        self.workers = sorted(theirs)
        self.client.run(_no_profiler)
        self.retries = self.client.run_on_scheduler(_allowed_failures)

    def describe(self) -> dict:
        return {"executor": self.name, "scheduler": self.address,
                "workers": len(self.workers), "worker_retries": self.retries}

    def run(self, jobs: list[Job]) -> Iterator[tuple[Job, dict]]:
        from distributed import as_completed

        topic = f"covtrack-sweep-{uuid.uuid4().hex}"
        starts: Counter = Counter()
        lock = threading.Lock()

        def started(event) -> None:
            with lock:
                starts[event[1]["case"]] += 1

        self.client.subscribe_topic(topic, started)
        ident = identity()
        futures = {}
        try:
            for job in jobs:
                payload = {"topic": topic, "case": job.case.slug, "identity": ident,
                           "scenario": dumps(job.case.scenario),
                           "source": job.case.scenario.source, "distributed": job.distributed}
                fut = self.client.submit(run_remote, payload, pure=False,
                                         key=f"covtrack-case-{job.case.slug}-{topic[-8:]}")
                futures[fut] = job
            for fut in as_completed(list(futures)):
                job = futures.pop(fut)
                result = self._result(fut)
                with lock:  # a KilledWorker result knows its own (a start event may be lost)
                    result.setdefault("attempts", max(1, starts[job.case.slug]))
                yield job, result
        finally:
            if futures:
                self.client.cancel(list(futures))
            self.client.unsubscribe_topic(topic)

    def _result(self, fut) -> dict:
        from concurrent.futures import CancelledError

        from distributed.scheduler import KilledWorker

        from covtrack.supervisor.output.recorder import describe

        try:
            return fut.result()
        except KilledWorker as exc:
            n = exc.allowed_failures + 1
            return {"outcome": "failed", "wall_time_s": None, "worker": None, "attempts": n,
                    "error": f"its worker died in each of {n} attempts (the scheduler's "
                             "allowed-failures + 1)"}
        except CancelledError as exc:
            raise ExecutorLost(f"the Dask scheduler {self.address} stopped running the "
                               f"cases ({_line(exc)})") from None
        except Exception as exc:
            return {"outcome": "failed", "wall_time_s": None, "worker": None,
                    "error": describe(exc)}

    def close(self) -> None:
        try:
            if self.owned:
                self.client.close()
            if self.cluster is not None:
                self.cluster.close()
        finally:
            self._log.setLevel(self._level)
