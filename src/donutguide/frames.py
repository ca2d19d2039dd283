"""A frame: pixels with the header and the file they came from."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from donutguide.sources.facts import FrameFacts

__all__ = ["Frame"]


@dataclass(frozen=True)
class Frame:
    """Pixels of one image and what is known about them.

    Attributes
    ----------
    data : ndarray, shape (height, width)
        The pixels as stored: integers are not rescaled (a positive linear
        scaling does not change a shift), so they stay in their cheapest dtype.
    header : mapping or None
        FITS header of the HDU (astropy ``Header``), or None for an array.
    path : str or None
        File the frame was read from.
    hdu : int or None
        Index of the HDU read.
    facts : FrameFacts or None
        What the header says about the exposure, read once where the frame came
        from (`donutguide.sources.facts.frame_facts`); None when not read yet.
    """

    data: np.ndarray
    header: Any = None
    path: str | None = None
    hdu: int | None = None
    facts: FrameFacts | None = None

    def keyword(self, name: str, default: Any = None) -> Any:
        """Return header keyword ``name``, or ``default`` when absent."""
        if self.header is None:
            return default
        return self.header.get(name, default)

    @property
    def name(self) -> str:
        """How to name the frame in messages: its path, or 'array'."""
        return self.path if self.path is not None else "array"
