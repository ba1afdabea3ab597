"""``python -m pmfc``: the pmfc command line (see :mod:`pmfc.cli`)."""

import sys

from .cli import main

sys.exit(main())
