"""``python -m covtrack …`` is ``covtrack …`` (``covtrack.entry``)."""

import sys

try:  # a Ctrl-C while the entry point is imported: one line, as in the entry point's own guard
    from covtrack.entry import main
except KeyboardInterrupt:
    import os

    os.write(2, b"covtrack: interrupted\n")
    os._exit(130)

sys.exit(main())
