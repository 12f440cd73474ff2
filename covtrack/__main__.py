"""``python -m covtrack …`` is ``covtrack …``."""

import os
import sys

try:
    from covtrack.supervisor.cli import main
except KeyboardInterrupt:  # Ctrl-C while Python imports covtrack: nothing has started yet
    print("covtrack: interrupted", file=sys.stderr)
    sys.exit(130)

code = main()
if code == 130:  # interrupted: everything is written and every child gone; the interpreter's
    sys.stdout.flush()  # own teardown (dropping Zenoh's objects) would add ~0.4 s before exit
    sys.stderr.flush()
    os._exit(code)
sys.exit(code)
