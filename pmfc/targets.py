"""Moved to :mod:`pmfc.planning.targets`; ``pmfc.targets`` stays an alias of it for existing imports."""

import sys

from .planning import targets as _moved

sys.modules[__name__] = _moved
