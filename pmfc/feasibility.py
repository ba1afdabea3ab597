"""Moved to :mod:`pmfc.planning.feasibility`; ``pmfc.feasibility`` stays an alias of it for existing imports."""

import sys

from .planning import feasibility as _moved

sys.modules[__name__] = _moved
