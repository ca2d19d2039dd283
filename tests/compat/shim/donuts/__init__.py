"""A package named ``donuts`` that is donutguide's drop-in, for the original's test suite."""

from donutguide.compat import Donuts

__all__ = ["Donuts"]
