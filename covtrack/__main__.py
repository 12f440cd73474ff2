"""``python -m covtrack …`` is ``covtrack …`` (``covtrack.entry``)."""

import sys

from covtrack.entry import main

sys.exit(main())
