"""The fork server: robot processes that start in milliseconds and share their imports.

Starting every process as a new interpreter (``python -m covtrack agent ...``,
``COVTRACK_LAUNCHER=spawn``) imports numpy, zenoh and covtrack again in each: ~0.3 s of CPU and
~40 MB per process, 115 of them one after the other on two cores at N = 100.  Instead,
``runtime.forkclient.ForkServer`` starts one process (``python -m
covtrack.runtime.forkserver``) that imports what the robots need once and opens no Zenoh
session; for every robot it is sent the robot's command line, its
log file and its credentials' pipe (``SCM_RIGHTS`` over a socket pair only the supervisor holds)
and forks twice:

- the first child forks the robot and exits, so the robot is re-parented to the supervisor,
  which made itself a child subreaper (``PR_SET_CHILD_SUBREAPER``): the robot is the
  supervisor's own child, its ``--parent`` is the supervisor's pid as for a spawned one, and the
  supervisor waits for it and reads its exit status like a ``subprocess`` child's;
- the robot starts a new session, takes the log as stdout/stderr and /dev/null as stdin, closes
  every other descriptor, shows its command line in ``/proc/PID/cmdline`` (``ps``), and runs
  ``covtrack.runtime.process_cli.main`` on it: exactly what ``python -m covtrack agent ...``
  runs, opening its own Zenoh session with its own credentials (``--credentials-fd N``).

The server never opens a Zenoh session (a forked Zenoh runtime does not work), exits when the
supervisor closes the socket or dies, and holds no secret: a credentials pipe passes through it
as a descriptor and is closed there once forked.  ``COVTRACK_LAUNCHER=spawn`` starts the robots
as new interpreters instead (docs/performance.md, "Knobs").
"""

from __future__ import annotations

import atexit
import contextlib
import ctypes
import gc
import json
import os
import socket
import sys
import time
import traceback

from covtrack.runtime.forkclient import MAX_MSG

# What the robots run, and scipy.special: an agent with importance functions imports it at its
# first centroid (~0.25 s of CPU, common.geometry.density); imported here it is shared.  No
# robot imports scipy.spatial (the layout's k-d tree check is the supervisor's: schema.load's
# check_layout), which took the server another ~0.2 s.
PRELOAD = ("covtrack.runtime.process_cli", "covtrack.agent.main", "covtrack.target.main",
           "covtrack.runtime.router", "scipy.special")


def serve(fd: int, parent: int) -> None:
    """Import the robots' modules, then fork one robot per request until the socket closes."""
    import importlib

    for name in PRELOAD:
        importlib.import_module(name)
    set_title([sys.executable, "-m", "covtrack.runtime.forkserver", f"--parent={parent}"])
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
            with contextlib.suppress(OSError, IndexError):  # the reason, where the run looks
                os.write(fds[0], f"covtrack: error: {answer['error']}\n".encode())
        finally:
            for f in fds:
                os.close(f)
        sock.send(json.dumps(answer).encode())


def _launch(request: dict, fds: list[int], sock: socket.socket) -> int:
    """Fork twice: the robot's pid, once its first parent has exited (so that it is
    re-parented to the supervisor).  Until it has called ``setsid`` its process group is not
    its own: ``supervisor.run.fleet`` then signals the pid itself."""
    read, write = os.pipe()
    try:
        mid = os.fork()
    except OSError:
        os.close(read)
        os.close(write)
        raise
    if mid == 0:  # the intermediate: fork the robot, say its pid, exit
        try:
            os.close(read)
            me = os.getpid()
            pid = os.fork()
            if pid == 0:
                os.close(write)
                _robot(request, fds, sock, me)
            os.write(write, str(pid).encode())
        except OSError as exc:
            os.write(write, f"error: fork: {exc}".encode())
        finally:
            os._exit(0)
    os.close(write)
    with os.fdopen(read, "rb") as f:
        text = f.read().decode()
    os.waitpid(mid, 0)  # now the robot is the supervisor's child
    if not text.isdigit():
        raise OSError(text.removeprefix("error: ") or "the new process died at once")
    return int(text)


def _robot(request: dict, fds: list[int], sock: socket.socket, mid: int) -> None:
    """The robot process: its own session, log and descriptors, then ``covtrack ...``."""
    code = 1
    try:
        sock.close()
        os.setsid()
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
    """``covtrack ARGS`` as ``python -m covtrack`` runs it (``agent``, ``target``, ``router``:
    ``runtime.process_cli``); the exit status."""
    from covtrack.runtime.process_cli import main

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
        print("usage: python -m covtrack.runtime.forkserver --fd=N --parent=PID",
              file=sys.stderr)
        return 2
    serve(fd, parent)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
