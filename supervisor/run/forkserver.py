"""The fork server: robot processes that start in milliseconds and share their imports.

``covtrack run`` used to start every process as a new interpreter (``python -m covtrack agent
...``), each importing numpy, zenoh and covtrack again: ~0.3 s of CPU and ~40 MB per process,
115 of them one after the other on two cores at N = 100.  Instead, :class:`ForkServer` starts
one process (``python -m covtrack.supervisor.run.forkserver``) that imports what the robots
need once and opens no Zenoh session; for every robot it is sent the robot's command line, its
log file and its credentials' pipe (``SCM_RIGHTS`` over a socket pair only the supervisor holds)
and forks twice:

- the first child forks the robot and exits, so the robot is re-parented to the supervisor,
  which made itself a child subreaper (``PR_SET_CHILD_SUBREAPER``): the robot is the
  supervisor's own child, its ``--parent`` is the supervisor's pid as before, and the
  supervisor waits for it and reads its exit status like a ``subprocess`` child's;
- the robot starts a new session, takes the log as stdout/stderr and /dev/null as stdin, closes
  every other descriptor, shows its command line in ``/proc/PID/cmdline`` (``ps``), and runs
  ``covtrack.supervisor.cli.main`` on it: exactly what ``python -m covtrack agent ...`` runs,
  opening its own Zenoh session with its own credentials (``--credentials-fd N``).

The server never opens a Zenoh session (a forked Zenoh runtime does not work), exits when the
supervisor closes the socket or dies, and holds no secret: a credentials pipe passes through it
as a descriptor and is closed there once forked.  ``COVTRACK_LAUNCHER=spawn`` starts the robots
as new interpreters again (docs/performance.md, "Swarm scale").
"""

from __future__ import annotations

import atexit
import ctypes
import gc
import json
import os
import socket
import subprocess
import sys
import time
import traceback

PRELOAD = ("covtrack.supervisor.cli", "covtrack.agent.main", "covtrack.target.main",
           "covtrack.runtime.router")
PR_SET_CHILD_SUBREAPER = 36
TITLE_ROOM = 4096  # bytes of command line a forked robot can show in /proc/PID/cmdline
MAX_MSG = 1 << 20
LAUNCHERS = ("fork", "spawn")
_subreapers = 0  # ForkServers of this process that need it to stay a subreaper


class ForkError(OSError):
    """The fork server could not start a process (its reason, e.g. a process limit)."""


def launcher() -> str:
    """``COVTRACK_LAUNCHER``: ``fork`` (the default on Linux) or ``spawn``."""
    value = os.environ.get("COVTRACK_LAUNCHER", "fork" if sys.platform == "linux" else "spawn")
    if value not in LAUNCHERS:
        raise ValueError(f"COVTRACK_LAUNCHER: must be fork or spawn, got {value!r}")
    return value


class Forked:
    """A robot started by the fork server: ``pid``, ``poll`` and ``wait`` as ``Popen``'s."""

    def __init__(self, pid: int, args: list[str]):
        self.pid, self.args, self.returncode = pid, args, None

    def poll(self) -> int | None:
        if self.returncode is None:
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
        self._open = True
        ours, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        self.sock = ours
        argv = [sys.executable, "-m", "covtrack.supervisor.run.forkserver",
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
        self.log = log_path

    def spawn(self, argv: list[str], log_path, credentials_fd: int | None = None) -> Forked:
        """Start ``argv`` (``python -m covtrack ...``), output appended to ``log_path``;
        ``credentials_fd``: a pipe the robot reads as ``--credentials-fd``."""
        with open(log_path, "ab") as out:
            fds = [out.fileno()] + ([] if credentials_fd is None else [credentials_fd])
            request = json.dumps({"argv": argv, "credentials": credentials_fd is not None})
            try:
                socket.send_fds(self.sock, [request.encode()], fds)
                reply = self.sock.recv(MAX_MSG)
            except OSError as exc:
                raise ForkError(f"the fork server is gone ({exc.strerror}; log {self.log})"
                                ) from None
        if not reply:
            raise ForkError(f"the fork server is gone (log {self.log})")
        answer = json.loads(reply)
        if "error" in answer:
            raise ForkError(answer["error"])
        return Forked(answer["pid"], argv)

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


# ---- the server's end -------------------------------------------------------------------------

def serve(fd: int, parent: int) -> None:
    """Import the robots' modules, then fork one robot per request until the socket closes."""
    import importlib

    for name in PRELOAD:
        importlib.import_module(name)
    set_title([sys.executable, "-m", "covtrack.supervisor.run.forkserver", f"--parent={parent}"])
    gc.collect()
    gc.freeze()  # the preloaded objects stay shared: the robots' collector never touches them
    sock = socket.socket(fileno=fd)
    while True:
        try:
            msg, fds, _flags, _addr = socket.recv_fds(sock, MAX_MSG, 2)
        except OSError:
            return
        if not msg:
            return  # the supervisor closed its end, or died
        try:
            answer = {"pid": _launch(json.loads(msg), fds, sock)}
        except OSError as exc:
            answer = {"error": f"cannot start a process: {exc}"}
        finally:
            for f in fds:
                os.close(f)
        sock.send(json.dumps(answer).encode())


def _launch(request: dict, fds: list[int], sock: socket.socket) -> int:
    """Fork twice: the robot's pid, once it leads its own session and its first parent has
    exited (so that it is re-parented to the supervisor and ``killpg(pid)`` reaches it)."""
    read, write = os.pipe()
    try:
        mid = os.fork()
    except OSError:
        os.close(read)
        os.close(write)
        raise
    if mid == 0:  # the intermediate: fork the robot and exit
        try:
            os.close(read)
            me = os.getpid()
            if os.fork() == 0:
                _robot(request, fds, sock, me, write)
        except OSError as exc:
            os.write(write, f"error: fork: {exc}".encode())
        finally:
            os._exit(0)
    os.close(write)
    with os.fdopen(read, "rb") as f:
        text = f.read().decode()  # until the robot (after setsid) and the intermediate close it
    os.waitpid(mid, 0)
    if not text.isdigit():
        raise OSError(text.removeprefix("error: ") or "the new process died at once")
    return int(text)


def _robot(request: dict, fds: list[int], sock: socket.socket, mid: int, report: int) -> None:
    """The robot process: its own session, log and descriptors, then ``covtrack ...``."""
    code = 1
    try:
        sock.close()
        os.setsid()
        os.write(report, str(os.getpid()).encode())
        os.close(report)
        log = fds[0]
        null = os.open(os.devnull, os.O_RDONLY)
        os.dup2(null, 0)
        os.dup2(log, 1)
        os.dup2(log, 2)
        keep = fds[1] if request.get("credentials") else None
        _close_all_but(keep)
        argv = list(request["argv"])
        if keep is not None:
            argv.append(f"--credentials-fd={keep}")
        while os.getppid() == mid:  # until the intermediate has exited
            time.sleep(0.0005)
        set_title(argv)
        sys.argv = [argv[0], *argv[3:]]
        code = _run(argv[3:])
    except BaseException:
        traceback.print_exc()
    finally:
        os._exit(code)


def _run(args: list[str]) -> int:
    """``covtrack ARGS`` as ``python -m covtrack`` runs it; the exit status."""
    from covtrack.supervisor.cli import main

    try:
        code = main(args)
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        if not isinstance(exc.code, int | None):
            print(exc.code, file=sys.stderr)
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        stream.flush()
    return code


def _close_all_but(keep: int | None) -> None:
    top = os.sysconf("SC_OPEN_MAX")
    if keep is None:
        os.closerange(3, top)
    else:
        os.closerange(3, keep)
        os.closerange(keep + 1, top)


def set_title(argv: list[str]) -> bool:
    """Show ``argv`` in ``/proc/self/cmdline`` (and ``ps``) by writing it over this process's
    original command line (NUL-separated, padded with NULs); False if it does not fit."""
    try:
        text = open("/proc/self/stat", "rb").read()
        fields = text[text.rindex(b")") + 2:].split()
        start, end = int(fields[45]), int(fields[46])  # arg_start, arg_end: fields 48, 49
    except (OSError, ValueError, IndexError):
        return False
    data = b"\0".join(a.encode() for a in argv) + b"\0"
    if len(data) > end - start:
        return False
    ctypes.memmove(start, data.ljust(end - start, b"\0"), end - start)
    return True


def main(argv: list[str]) -> int:
    fd = parent = None
    for arg in argv:
        if arg.startswith("--fd="):
            fd = int(arg[5:])
        elif arg.startswith("--parent="):
            parent = int(arg[9:])
    if fd is None or parent is None:
        print("usage: python -m covtrack.supervisor.run.forkserver --fd=N --parent=PID",
              file=sys.stderr)
        return 2
    serve(fd, parent)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
