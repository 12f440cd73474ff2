"""Which processes a test started, by process id, and whether any of them outlived the run.

``ProcessWatch`` is a context manager: while it is open, a thread walks ``/proc/*/stat`` (Linux,
proc(5)) every ``interval`` seconds and records every descendant of the test's process, i.e.
every process whose parent is the test or an already recorded process, with its start time
(field 22 of ``stat``, clock ticks since boot), so that a reused pid is never taken for it.  A
process orphaned by its parent's death is re-parented to init; it stays recorded, and so does
any process it starts afterwards.  Processes that were already descendants when the watch opened
(left by an earlier test) are not counted.  After the run, ``assert_none_alive`` waits a short
grace for the recorded processes to exit and fails naming every survivor (pid and command line).
Zombies count as exited.
"""

from __future__ import annotations

import os
import threading
import time
from dataclasses import dataclass
from pathlib import Path

PROC = Path("/proc")


@dataclass(frozen=True, slots=True)
class Proc:
    pid: int
    start: int  # clock ticks after boot: (pid, start) names one process for good
    cmdline: str


def _stat(pid: int) -> tuple[int, int, str] | None:
    """(parent pid, start time, state) of a live process, None if there is none."""
    try:
        raw = (PROC / str(pid) / "stat").read_bytes()
    except OSError:
        return None
    fields = raw[raw.rindex(b")") + 2:].split()  # the command name may hold spaces and ')'
    return int(fields[1]), int(fields[19]), fields[0].decode()


def _cmdline(pid: int) -> str:
    try:
        raw = (PROC / str(pid) / "cmdline").read_bytes()
    except OSError:
        return ""
    return raw.replace(b"\0", b" ").decode(errors="replace").strip()


def _table() -> dict[int, tuple[int, int, str]]:
    out = {}
    for entry in os.listdir(PROC):
        if entry.isdigit() and (st := _stat(int(entry))) is not None:
            out[int(entry)] = st
    return out


def is_alive(p: Proc) -> bool:
    st = _stat(p.pid)
    return st is not None and st[1] == p.start and st[2] != "Z"


class ProcessWatch:
    """Records the descendants of this process while open (see the module docstring)."""

    def __init__(self, interval: float = 0.1):
        self.root = os.getpid()
        self.interval = interval
        self._seen: dict[tuple[int, int], Proc] = {}
        self._before: set[tuple[int, int]] = set()
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="process-watch", daemon=True)

    def start(self) -> ProcessWatch:
        """Begin recording (``with ProcessWatch() as w:`` calls this and ``stop``)."""
        self._scan()
        self._before = set(self._seen)
        self._seen.clear()
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop the thread after one last scan (idempotent)."""
        if not self._stop.is_set():
            self._stop.set()
            self._thread.join(timeout=10)
            self._scan()

    def __enter__(self) -> ProcessWatch:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def _run(self) -> None:
        while not self._stop.wait(self.interval):
            self._scan()

    def _scan(self) -> None:
        table = _table()
        children: dict[int, list[int]] = {}
        for pid, (ppid, _start, _state) in table.items():
            children.setdefault(ppid, []).append(pid)
        with self._lock:
            known = {self.root} | {p.pid for p in self._seen.values()
                                   if table.get(p.pid, (0, -1))[1] == p.start}
            todo = list(known)
            while todo:
                for child in children.get(todo.pop(), ()):
                    key = (child, table[child][1])
                    if key in self._before or child in known:
                        continue
                    known.add(child)
                    todo.append(child)
                    self._seen[key] = Proc(child, key[1], _cmdline(child))
            for key, p in self._seen.items():  # a child seen between fork and exec: refresh
                if p.pid in table and table[p.pid][1] == p.start:
                    self._seen[key] = Proc(p.pid, p.start, _cmdline(p.pid) or p.cmdline)

    @property
    def started(self) -> list[Proc]:
        """Every process recorded so far, in pid order."""
        with self._lock:
            return sorted(self._seen.values(), key=lambda p: p.pid)

    def started_with(self, *phrases: str) -> list[Proc]:
        """The recorded processes whose command line holds every one of ``phrases``, each as
        whole words (``started_with("agent", "--id 3")``)."""
        return [p for p in self.started
                if all(f" {ph} " in f" {p.cmdline} " for ph in phrases)]

    def alive(self) -> list[Proc]:
        return [p for p in self.started if is_alive(p)]

    def assert_none_alive(self, grace_s: float = 10.0) -> None:
        """Fail if a recorded process is still running ``grace_s`` seconds from now."""
        deadline = time.monotonic() + grace_s
        while (left := self.alive()) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not left, "processes outlived the run:\n" + "\n".join(
            f"  pid {p.pid}: {p.cmdline}" for p in left)

    def kill_survivors(self, sig: int = 9) -> None:
        """Clean-up for a ``finally``: signal every recorded process that is still running."""
        for p in self.alive():
            try:
                os.kill(p.pid, sig)
            except ProcessLookupError:
                pass


def default_sigint() -> None:
    """``preexec_fn`` of a child the test will Ctrl-C: SIGINT back to its default.

    A shell without job control starts background commands with SIGINT ignored, and an ignored
    signal stays ignored across exec, so Python in the child would never raise KeyboardInterrupt
    (a test suite started in the background would then fail its Ctrl-C tests for no fault of
    covtrack's)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_DFL)


def steps_written(run: Path) -> int:
    """Lines in ``run/steps.jsonl`` (0 before it exists)."""
    try:
        return len((run / "steps.jsonl").read_text().splitlines())
    except FileNotFoundError:
        return 0


def importing_zenoh(pid: int) -> bool:
    """Whether process ``pid`` has loaded Zenoh's library (covtrack's imports are under way)."""
    try:
        return "zenoh" in Path(f"/proc/{pid}/maps").read_text()
    except OSError:
        return False
