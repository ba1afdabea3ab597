"""Moved to :mod:`pmfc.planning.sweeping`; ``pmfc.sweeping`` stays an alias of it for existing imports."""

import sys

from .planning import sweeping as _moved

sys.modules[__name__] = _moved
