"""Dithering: moving the lock position between exposures, as imaging programs ask.

PHD2's rule: an offset of ``amount`` × U(−1, 1) px along each mount axis (RA
only when asked), turned into camera pixels through the calibration. Every
offset is taken from the *original* lock position, so a night of dithers
scatters the stars about the first reference instead of walking away from it;
an RA-only dither keeps the Dec offset in force (the mount is sent no Dec pulse).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from donutguide.errors import InputError
from donutguide.guide.calibration import Calibration

__all__ = ["LockOffset", "dither_move", "dither_offset"]


@dataclass(frozen=True)
class LockOffset:
    """Where the lock position is, in px from the original one (camera x, y)."""

    dx: float = 0.0
    dy: float = 0.0

    def error(self, shift: tuple[float, float]) -> tuple[float, float]:
        """The stars' distance from this lock (x, y px), for their ``shift`` from the
        reference."""
        return shift[0] - self.dx, shift[1] - self.dy


def dither_offset(
    amount: float,
    calibration: Calibration,
    rng: np.random.Generator,
    *,
    ra_only: bool = False,
    keep: LockOffset | None = None,
) -> LockOffset:
    """A new lock offset from the original lock position: PHD2's random dither.

    Parameters
    ----------
    amount : float
        The largest offset along each mount axis, px.
    calibration : Calibration
        Gives the directions of the RA and Dec axes in the frame.
    rng : numpy.random.Generator
    ra_only : bool
        Keep Dec where it is (offset along RA only).
    keep : LockOffset or None
        The lock offset in force, whose Dec part an RA-only dither keeps (None: the
        original lock's, 0).
    """
    if isinstance(amount, bool) or not isinstance(amount, (int, float)):
        msg = f"dither amount must be a number of pixels, got {amount!r}"
        raise InputError(msg)
    if not math.isfinite(amount) or amount <= 0:
        msg = f"dither amount must be positive and finite, got {amount!r} px"
        raise InputError(msg)
    axes = calibration.matrix / np.linalg.norm(calibration.matrix, axis=0)
    ra = amount * rng.uniform(-1.0, 1.0)
    if ra_only:
        kept = keep or LockOffset()
        dec = float(np.linalg.solve(axes, [kept.dx, kept.dy])[1])
    else:
        dec = amount * rng.uniform(-1.0, 1.0)
    dx, dy = axes @ np.array([ra, dec])
    return LockOffset(float(dx), float(dy))


def dither_move(calibration: Calibration, old: LockOffset, new: LockOffset) -> np.ndarray:
    """The signed pulses (ms; + West, + North) that carry the stars from ``old`` to ``new``."""
    return calibration.to_mount((new.dx - old.dx, new.dy - old.dy))
