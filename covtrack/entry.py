"""The ``covtrack`` command's entry point (``python -m covtrack`` and the installed script).

``covtrack agent``, ``target`` and ``router`` (the processes a run is made of) go to
``runtime.process_cli`` and import nothing of ``covtrack.supervisor``; every other verb goes to
``supervisor.cli``.

The command's module is imported here, inside a guard: a Ctrl-C while Python imports covtrack (a
second or more on a loaded machine) ends in one line and exit status 130, not a traceback. An
interrupted command exits without the interpreter's teardown (~0.4 s of dropping Zenoh's
objects), once its output is flushed (``_exit_now``): everything is written and every child is
gone by then.  Every other command exits so too, once its report is out and the ``atexit``
functions have run: from the report to the exit (milliseconds) is the only time a Ctrl-C is
ignored (docs/faults.md, "Interrupts").
"""

import os
import signal
import sys

PROCESS_VERBS = ("agent", "target", "router")  # runtime.process_cli.VERBS
_SWALLOWED = []  # Ctrl-Cs that Python dropped while covtrack was imported


def _unraisable(hook):
    """``sys.unraisablehook`` for the imports: a KeyboardInterrupt raised inside a callback they
    run (importlib's module-lock weakref callback, seen) is "ignored" by Python, and the command
    would go on as if no Ctrl-C had come; it is noted instead (and not printed)."""
    def unraisable(info) -> None:
        if isinstance(info.exc_value, KeyboardInterrupt):
            _SWALLOWED.append(info.exc_value)
        else:
            hook(info)
    return unraisable


def _redelivered(hook):
    """``sys.unraisablehook`` for the command: a KeyboardInterrupt that Python would drop
    inside a callback (a ``WeakSet`` callback while matplotlib draws, seen) is sent again as a
    SIGINT 5 ms later, from a thread, for whatever handler is in place once the callback is
    over (sent at once, its handler would run inside this hook, and be dropped again)."""
    def unraisable(info) -> None:
        if isinstance(info.exc_value, KeyboardInterrupt):
            import threading

            threading.Timer(0.005, os.kill, (os.getpid(), signal.SIGINT)).start()
        else:
            hook(info)
    return unraisable


def main() -> int:
    try:
        previous, sys.unraisablehook = sys.unraisablehook, _unraisable(sys.unraisablehook)
        try:
            if sys.argv[1:2] and sys.argv[1] in PROCESS_VERBS:
                from covtrack.runtime.process_cli import main as cli_main
            else:
                from covtrack.supervisor.cli import main as cli_main
        finally:
            sys.unraisablehook = previous
        if _SWALLOWED:
            raise KeyboardInterrupt
        sys.unraisablehook = _redelivered(previous)
        code = cli_main()
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # the report is out: the command is over
    except KeyboardInterrupt:  # during the imports, or in the instant before the report
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # the message below is the last word
        print("covtrack: interrupted", file=sys.stderr)
        _exit_now(130)
    import atexit

    atexit._run_exitfuncs()  # as the interpreter would (rerun's, logging's), SIGINT ignored
    _exit_now(code)  # everything is written: no teardown, in which a Ctrl-C would be lost
    return code


def _exit_now(code: int) -> None:
    """Flush and exit without the interpreter's teardown.  Also the only sure way to exit 130
    after a Ctrl-C during the imports: a KeyboardInterrupt that crossed code run by the C API
    (an extension module's import) leaves CPython's "unhandled KeyboardInterrupt" flag set even
    once caught, and the interpreter then kills itself with SIGINT at exit (status -2, seen)."""
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
