"""``python -m ltplan.cli``: the ``ltplan`` command."""

import sys

from . import main

sys.exit(main())
