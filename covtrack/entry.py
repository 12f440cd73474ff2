"""The ``covtrack`` command's entry point (``python -m covtrack`` and the installed script).

``supervisor.cli`` is imported here, inside a guard: a Ctrl-C while Python imports covtrack (a
second or more on a loaded machine) ends in one line and exit status 130, not a traceback. An
interrupted command exits without the interpreter's teardown (~0.4 s of dropping Zenoh's
objects), once its output is flushed: everything is written and every child is gone by then.
"""

import os
import sys


def main() -> int:
    try:
        from covtrack.supervisor.cli import main as cli_main
    except KeyboardInterrupt:  # nothing has started yet
        print("covtrack: interrupted", file=sys.stderr)
        return 130
    code = cli_main()
    if code == 130:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    return code
