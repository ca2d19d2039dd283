"""The engine's one-dimensional pieces for callers outside it: the shift of one
projection against another, and a band-limited move of an image."""

from __future__ import annotations

import numpy as np

from donutguide.measure.coarse.correlate import AxisReference
from donutguide.measure.coarse.subpixel import fourier_shift

__all__ = ["profile_shift", "shift_image"]


def profile_shift(
    reference: np.ndarray,
    profile: np.ndarray,
    *,
    max_shift: float,
    noise: float = 1e-3,
    estimator: str = "fourier",
) -> tuple[int, float]:
    """How far ``profile`` moved from ``reference`` (1-D, same length, px).

    Returns the whole-pixel correlation peak and the sub-pixel shift refined from
    it, as the engine finds them along one axis (no edge taper, no low-pass).
    """
    axis = AxisReference(reference, noise, max_shift, estimator, None, edge=0)
    found = axis.correlate(profile, noise)
    whole = int(found.candidates[0])
    return whole, float(axis.refine(found, whole, noise).shift)


def shift_image(image, dx: float, dy: float) -> np.ndarray:
    """``image`` moved by (``dx``, ``dy``) px, band-limited (what comes in at the edges
    is the image's median level)."""
    image = np.asarray(image, dtype=float)
    level = float(np.median(image))
    return fourier_shift(fourier_shift(image - level, dx, axis=1), dy, axis=0) + level
