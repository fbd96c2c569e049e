"""``python -m ltplan.sweep SWEEP ...``: ``ltplan sweep`` on its own."""

import sys

from .command import main

sys.exit(main())
