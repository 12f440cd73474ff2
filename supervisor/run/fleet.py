"""The child processes of one run (``supervisor.run.launch``): start, watch, kill, shut down.

Children are started in their own process groups, their output going to
``RUN_DIR/logs/<name>.log``: ``covtrack ...`` processes are forked by the run's fork server
(``runtime.forkserver``, which never opens a Zenoh session), or started with
``subprocess`` as new interpreters when ``COVTRACK_LAUNCHER=spawn``.  A child's credentials
(``runtime.access``) are handed over in a pipe it inherits, so they appear neither on a command
line (``ps``) nor in its environment nor in a file.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from covtrack.runtime.access import handover
from covtrack.runtime.forkclient import Forked, ForkError, ForkServer, launcher
from covtrack.supervisor.run.distributed import RunAborted


@dataclass
class Child:
    name: str
    proc: subprocess.Popen | Forked
    log: Path


@dataclass
class Fleet:
    """The child processes of one run."""

    logs: Path
    children: dict[str, Child] = field(default_factory=dict)
    retired: list[Child] = field(default_factory=list)
    launcher: str = field(default_factory=launcher)  # "fork" or "spawn" (COVTRACK_LAUNCHER)
    server: ForkServer | None = None

    def spawn(self, name: str, argv: list[str], credentials: str | None = None) -> Child:
        """Start ``argv``; ``credentials`` (``runtime.access``) reach the child through an
        inherited pipe, named by ``--credentials-fd N``: never on its command line or on disk."""
        log = self.logs / f"{name}.log"
        fd = None if credentials is None else handover(credentials)
        extra = [] if fd is None else [f"--credentials-fd={fd}"]
        try:
            if self._forks(argv):
                proc = self.server.spawn(argv, log, fd)  # it adds --credentials-fd itself
            else:
                with open(log, "ab") as out:
                    proc = subprocess.Popen([*argv, *extra], stdout=out,
                                            stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                            start_new_session=True,
                                            pass_fds=() if fd is None else (fd,))
        finally:
            if fd is not None:
                os.close(fd)  # the child holds its own copy; it reads it once
        if name in self.children:
            self.retired.append(self.children[name])
        child = self.children[name] = Child(name, proc, log)
        return child

    def _forks(self, argv: list[str]) -> bool:
        """Whether ``argv`` (``python -m covtrack ...``) goes to the fork server, started on
        first use; without PR_SET_CHILD_SUBREAPER the fleet falls back to spawning."""
        if self.launcher != "fork" or argv[:3] != [sys.executable, "-m", "covtrack"]:
            return False
        if self.server is None:
            try:
                self.server = ForkServer(self.logs / "forkserver.log")
            except ForkError:
                self.launcher = "spawn"
                return False
        return True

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
        if self.server is not None:
            self.server.close(grace_s)


def _signal(proc: subprocess.Popen | Forked, sig: int) -> None:
    with contextlib.suppress(ProcessLookupError):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:  # a forked robot that has not called setsid yet
            if isinstance(proc, Forked):
                os.kill(proc.pid, sig)
            else:
                raise


def _tail(path: Path, lines: int = 3) -> str:
    try:
        text = path.read_text(errors="replace").strip().splitlines()
    except OSError:
        return ""
    return " | ".join(text[-lines:])
