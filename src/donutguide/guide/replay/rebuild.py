"""The open-loop error of one guiding section, rebuilt from its log.

As PHD2's own Gaussian-process performance test rebuilds it: the error a frame would
have had with no guiding is its raw distance plus every pulse sent before it (as the
distance it moved the star, `LogSection.ra_pulse_px`), with the lock's
moves (dithers, a new lock position) undone so that the error is measured from the
section's first lock position throughout. With ``backlash_dec_ms``, the Dec pulses sent
pass through that much play first (`Backlash`): a reversal's first part moved nothing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from donutguide.guide.replay.backlash import Backlash
from donutguide.guide.replay.log import LogSection

__all__ = ["OpenLoop", "rebuild"]


@dataclass(frozen=True)
class OpenLoop:
    """A section's open-loop error (px along RA and Dec, from its first lock position)."""

    section: LogSection
    ra: np.ndarray
    dec: np.ndarray
    backlash_dec_ms: float = 0.0

    @property
    def time(self) -> np.ndarray:
        """Seconds since the section began, per frame."""
        return self.section.time


def _before(pulses: np.ndarray) -> np.ndarray:
    """Per frame, the sum of the pulses sent after every earlier frame."""
    return np.concatenate(([0.0], np.cumsum(pulses)[:-1]))


def rebuild(section: LogSection, backlash_dec_ms: float = 0.0) -> OpenLoop:
    """The open-loop error of ``section`` (see the module's note)."""
    dec_px = section.dec_pulse_px
    if backlash_dec_ms > 0:
        play, rate = Backlash(backlash_dec_ms), section.y_rate / 1000.0
        dec_px = np.array([play.move(px / rate) * rate for px in dec_px])
    ra = section.ra_raw + section.lock_ra + _before(section.ra_pulse_px)
    dec = section.dec_raw + section.lock_dec + _before(dec_px)
    return OpenLoop(section, ra, dec, backlash_dec_ms)
