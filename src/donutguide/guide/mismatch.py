"""Telling a new field from a bad frame when the reference key stays the same.

Without ``OBJECT`` in the headers, two fields taken with the same camera, filter and
binning share a reference key: night 2's field would be measured against night 1's
reference and every frame refused. A frame that holds starlight enough to be a
reference, yet does not line up with the reference in 2-D, says the field changed:
at once when the reference came from the library (it was never checked against
tonight's sky), after a few such frames in a row when it was taken tonight (one
odd frame, a satellite, a passing cloud, is not a new field).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from donutguide.measure.shift import Shift
from donutguide.reference import Reference

__all__ = ["FieldCheck"]

_FRAMES_TONIGHT = 3  # frames in a row that must not match a reference taken tonight


@dataclass
class FieldCheck:
    """Counts the frames in a row that hold stars but do not match the reference.

    Parameters
    ----------
    min_signal_to_noise : float
        Starlight a frame needs to be a reference itself (below it, clouds: wait).
    """

    min_signal_to_noise: float
    in_a_row: int = 0
    confirmed: bool = True  # the reference matched a frame of tonight's sky

    def reset(self, *, from_library: bool) -> None:
        """A new reference (from the library: not yet seen to match tonight's sky)."""
        self.in_a_row = 0
        self.confirmed = not from_library

    def new_field(self, shift: Shift, image: np.ndarray, options: dict) -> bool:
        """Whether the frame (``image``, measured as ``shift``) shows a new field."""
        if shift.ok or not shift.code.another_field:
            self.in_a_row = 0
            self.confirmed = self.confirmed or shift.ok
            return False
        if Reference(image, **options).signal_to_noise < self.min_signal_to_noise:
            return False  # too little light to say anything: clouds, not a new field
        self.in_a_row += 1
        return not self.confirmed or self.in_a_row >= _FRAMES_TONIGHT
