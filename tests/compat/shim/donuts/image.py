"""``donuts.image``: the original's module path for the base of ``image_class``."""

from donutguide.compat import Image

__all__ = ["Image"]
