"""``donuts.donuts``: the original's module path for the `Donuts` class."""

from donutguide.compat import Donuts

__all__ = ["Donuts"]
