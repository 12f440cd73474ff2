"""``python -m covtrack …`` is ``covtrack …``."""

import sys

from covtrack.supervisor.cli import main

sys.exit(main())
