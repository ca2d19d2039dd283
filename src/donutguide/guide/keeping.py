"""Keeping the reference: which one a frame is measured against, where it comes from
(the library, or the frame itself), whether the field still matches it, and whether
it turned.

A frame under a new key (field, filter, binning, size, pier side) takes the
library's reference for that key, else becomes the reference itself when it holds
starlight enough. Under the same key, frames that hold stars yet do not match say
the field changed (`FieldCheck`): at once for a reference from the library, after a
few in a row for one taken tonight, whose loss is then told (`StarLost`) and handled
by the ``star_lost`` policy (wait for the stars, or take the frame as the new
reference, with a warning).
"""

from __future__ import annotations

import numpy as np

from donutguide.frames import Frame
from donutguide.guide.mismatch import FieldCheck
from donutguide.guide.references import ReferenceLibrary
from donutguide.guide.turn import TurnWatch
from donutguide.measure.shift import Shift
from donutguide.reference import Reference
from donutguide.settings import GuideSettings

__all__ = ["MIN_REFERENCE_SNR", "ReferenceKeeping"]

MIN_REFERENCE_SNR = 1.0  # a first frame fainter than this waits for a better one


class ReferenceKeeping:
    """The reference in use, its key and name, and the watches on it.

    Parameters
    ----------
    library : ReferenceLibrary
        Where references are kept between runs.
    settings : GuideSettings
        The measure options and ``max_shift`` of every reference; ``control.max_rotation``.
    """

    def __init__(self, library: ReferenceLibrary, settings: GuideSettings):
        self.library, self.settings = library, settings
        self.reference: Reference | None = None
        self.name = ""
        self.key: dict | None = None
        self.fields = FieldCheck(MIN_REFERENCE_SNR)
        self.turns = TurnWatch(settings.control.max_rotation)
        self.lost = False  # the loss of tonight's stars was told

    def is_new_key(self, key: dict) -> bool:
        """Whether a frame under ``key`` needs another reference."""
        return self.key is None or key != self.key

    def candidate(self, frame: Frame, key: dict) -> tuple[Reference, bool]:
        """The reference for ``key``: the library's (True) or the frame's (False)."""
        stored = self.library.load(key)
        image = stored if stored is not None else frame.data
        return Reference(image, **self.settings.reference_options()), stored is not None

    @staticmethod
    def too_faint(candidate: Reference) -> bool:
        """Whether a frame's own reference holds too little starlight to guide on."""
        return candidate.signal_to_noise < MIN_REFERENCE_SNR

    def adopt(
        self, candidate: Reference, name: str, key: dict, image: np.ndarray | None = None
    ) -> None:
        """Guide on ``candidate`` from now on (``image``: the frame it was made from, kept
        in the library; None for one from the library)."""
        if image is not None:
            self.library.save(key, image)
        self.key, self.reference, self.name = key, candidate, name
        self.fields.reset(from_library=image is None)
        self.turns.reset()
        self.lost = False

    def new_field(self, shift: Shift, frame: Frame) -> tuple[bool, bool]:
        """Whether the frame shows another field, and whether that is tonight's stars lost
        (the reference had matched tonight's sky)."""
        confirmed = self.fields.confirmed
        changed = self.fields.new_field(shift, frame.data, self.settings.reference_options())
        if shift.ok:
            self.lost = False
        return changed, changed and confirmed

    def from_frame(self, frame: Frame) -> Reference:
        """A reference made from ``frame`` under the same key."""
        return Reference(frame.data, **self.settings.reference_options())

    def turned(self, name: str, rotation: float) -> str:
        """What to say of the field's turn since the reference, or ''."""
        return self.turns.check(name, rotation)
