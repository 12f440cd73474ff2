"""The child processes of one run (``supervisor.run.launch``): start, watch, kill, shut down.

Children are started with ``subprocess`` in their own process groups (never fork after a Zenoh
session is open), their output going to ``RUN_DIR/logs/<name>.log``.  A child's credentials
(``runtime.access``) are handed over in a pipe it inherits, so they appear neither on a command
line (``ps``) nor in its environment nor in a file.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

from covtrack.runtime.access import handover
from covtrack.supervisor.run.distributed import RunAborted


@dataclass
class Child:
    name: str
    proc: subprocess.Popen
    log: Path


@dataclass
class Fleet:
    """The child processes of one run."""

    logs: Path
    children: dict[str, Child] = field(default_factory=dict)
    retired: list[Child] = field(default_factory=list)

    def spawn(self, name: str, argv: list[str], credentials: str | None = None) -> Child:
        """Start ``argv``; ``credentials`` (``runtime.access``) reach the child through an
        inherited pipe, named by ``--credentials-fd N``: never on its command line or on disk."""
        log = self.logs / f"{name}.log"
        fd = None if credentials is None else handover(credentials)
        extra = [] if fd is None else [f"--credentials-fd={fd}"]
        try:
            with open(log, "ab") as out:
                proc = subprocess.Popen([*argv, *extra], stdout=out, stderr=subprocess.STDOUT,
                                        stdin=subprocess.DEVNULL, start_new_session=True,
                                        pass_fds=() if fd is None else (fd,))
        finally:
            if fd is not None:
                os.close(fd)  # the child holds its own copy; it reads it once
        if name in self.children:
            self.retired.append(self.children[name])
        child = self.children[name] = Child(name, proc, log)
        return child

    def check(self) -> None:
        """Raise RunAborted if a child exited on its own (naming it and its log)."""
        for c in self.children.values():
            code = c.proc.poll()
            if code is not None and code != -signal.SIGKILL:
                tail = _tail(c.log)
                raise RunAborted(f"{c.name} exited with status {code} (log {c.log}): {tail}")

    def kill(self, name: str, sig: int = signal.SIGKILL) -> None:
        c = self.children.get(name)
        if c is not None and c.proc.poll() is None:
            _signal(c.proc, sig)
            if sig == signal.SIGKILL:
                c.proc.wait()

    def shutdown(self, grace_s: float = 5.0) -> None:
        everyone = [*self.children.values(), *self.retired]
        for c in everyone:
            if c.proc.poll() is None:
                _signal(c.proc, signal.SIGTERM)
        deadline = time.monotonic() + grace_s
        for c in everyone:
            try:
                c.proc.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                _signal(c.proc, signal.SIGKILL)
                c.proc.wait()


def _signal(proc: subprocess.Popen, sig: int) -> None:
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, sig)


def _tail(path: Path, lines: int = 3) -> str:
    try:
        text = path.read_text(errors="replace").strip().splitlines()
    except OSError:
        return ""
    return " | ".join(text[-lines:])
