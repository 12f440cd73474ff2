"""The supervisor's end of the fork server (``runtime.forkserver``, whose docstring
tells the whole story): start it, ask it for processes, wait for them, stop it.

A forked robot is re-parented to this process, which makes itself a child subreaper for as long
as a fork server of it is open: :class:`Forked` then waits for it and reads its exit status as
``subprocess.Popen`` does for its own children.
"""

from __future__ import annotations

import collections
import contextlib
import ctypes
import json
import os
import select
import socket
import subprocess
import sys
import time

MAX_MSG = 1 << 20
ANSWER_TIMEOUT_S = 60.0  # a fork takes milliseconds; a server silent this long is taken as hung
PR_SET_CHILD_SUBREAPER = 36
TITLE_ROOM = 4096  # bytes of command line a forked robot can show in /proc/PID/cmdline
LAUNCHERS = ("fork", "spawn")
_subreapers = 0  # ForkServers of this process that need it to stay a subreaper


def launcher() -> str:
    """``COVTRACK_LAUNCHER``: ``fork`` (the default on Linux) or ``spawn``."""
    value = os.environ.get("COVTRACK_LAUNCHER", "fork" if sys.platform == "linux" else "spawn")
    if value not in LAUNCHERS:
        raise ValueError(f"COVTRACK_LAUNCHER: must be fork or spawn, got {value!r}")
    return value


class ForkError(OSError):
    """The fork server could not start a process (its reason, e.g. a process limit)."""


class Forked:
    """A robot started by the fork server: ``pid``, ``poll`` and ``wait`` as ``Popen``'s.

    Requests are pipelined: the pid is read from the server's answer when first needed.  A
    process the server could not start has exited with status 127 (the reason is in its log)."""

    def __init__(self, args: list[str], server: ForkServer):
        self.args, self.returncode, self._pid, self._server = args, None, None, server

    @property
    def pid(self) -> int | None:
        if self._pid is None and self.returncode is None:
            self._server.resolve(self)
        return self._pid

    def poll(self) -> int | None:
        if self.returncode is None and self.pid is not None:
            try:
                pid, status = os.waitpid(self.pid, os.WNOHANG)
            except ChildProcessError:  # reaped elsewhere: gone, status unknown
                self.returncode = -1
                return self.returncode
            if pid:
                self.returncode = os.waitstatus_to_exitcode(status)
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        deadline = None if timeout is None else time.monotonic() + timeout
        pause = 0.001
        while self.poll() is None:
            if deadline is not None and time.monotonic() >= deadline:
                raise subprocess.TimeoutExpired(self.args, timeout)
            time.sleep(pause if deadline is None else min(pause, max(0.0, deadline -
                                                                     time.monotonic())))
            pause = min(pause * 2, 0.05)
        return self.returncode


class ForkServer:
    """The supervisor's end: start the server, ask it for processes, stop it."""

    def __init__(self, log_path):
        if not _subreaper(True):
            raise ForkError("prctl(PR_SET_CHILD_SUBREAPER) is not available")
        global _subreapers
        _subreapers += 1
        self._open, self.log, self._pending = True, log_path, collections.deque()
        ours, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        self.sock = ours
        argv = [sys.executable, "-m", "covtrack.runtime.forkserver",
                f"--fd={theirs.fileno()}", f"--parent={os.getpid()}", "-" * TITLE_ROOM]
        try:
            with open(log_path, "ab") as out:
                self.proc = subprocess.Popen(argv, stdout=out, stderr=subprocess.STDOUT,
                                             stdin=subprocess.DEVNULL, start_new_session=True,
                                             pass_fds=(theirs.fileno(),))
        except BaseException:
            self.close()
            raise
        finally:
            theirs.close()

    def spawn(self, argv: list[str], log_path, credentials_fd: int | None = None) -> Forked:
        """Ask for ``argv`` (``python -m covtrack ...``), output appended to ``log_path``;
        ``credentials_fd``: a pipe the robot reads as ``--credentials-fd``.  Returns at once
        (the descriptors travel with the request; the caller may close its copies)."""
        while self._pending and self._answer(block=False):
            pass  # read the answers already there: the server never waits on a full socket
        with open(log_path, "ab") as out:
            fds = [out.fileno()] + ([] if credentials_fd is None else [credentials_fd])
            request = json.dumps({"argv": argv, "credentials": credentials_fd is not None})
            try:
                socket.send_fds(self.sock, [request.encode()], fds)
            except OSError as exc:
                raise ForkError(f"the fork server is gone ({exc.strerror}; log {self.log})"
                                ) from None
        child = Forked(argv, self)
        self._pending.append(child)
        return child

    def resolve(self, child: Forked) -> None:
        """Read answers until ``child``'s."""
        while child in self._pending:
            self._answer(block=True)

    def _answer(self, block: bool) -> bool:
        """Take the next answer (False: none there yet, when not blocking).  A server that is
        gone, or silent for ANSWER_TIMEOUT_S, fails every pending request."""
        try:
            if block and not select.select([self.sock], [], [], ANSWER_TIMEOUT_S)[0]:
                reply = b""
            else:
                reply = self.sock.recv(MAX_MSG, 0 if block else socket.MSG_DONTWAIT)
        except BlockingIOError:
            return False
        except OSError:
            reply = b""
        if not reply:
            while self._pending:
                self._pending.popleft().returncode = 127
            with contextlib.suppress(OSError):  # a late answer must not be taken for another's
                self.sock.shutdown(socket.SHUT_RDWR)
            return True
        child = self._pending.popleft()
        answer = json.loads(reply)
        if "pid" in answer:
            child._pid = answer["pid"]
        else:
            child.returncode = 127  # like a shell's command that could not start
        return True

    def close(self, grace_s: float = 5.0) -> None:
        """Stop the server (it exits when its socket closes) and end the subreaper role."""
        global _subreapers
        if not self._open:
            return
        self._open = False
        self.sock.close()
        proc = getattr(self, "proc", None)
        if proc is not None:
            try:
                proc.wait(timeout=grace_s)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        _subreapers -= 1
        if _subreapers == 0:
            _subreaper(False)


def _subreaper(on: bool) -> bool:
    """Make this process the child subreaper of its descendants (Linux >= 3.4), or stop."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(PR_SET_CHILD_SUBREAPER, int(on), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False
