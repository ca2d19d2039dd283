"""A small 8-bit picture of a frame for the guider's events (a monitor shows it)."""

from __future__ import annotations

import math

import numpy as np

from donutguide.guide.events import PREVIEW_SIZE

__all__ = ["preview"]

_DARK, _BRIGHT = 1.0, 99.5  # percentiles shown as black and as white


def preview(image: np.ndarray, size: int = PREVIEW_SIZE) -> np.ndarray:
    """``image`` cut to at most ``size`` px a side (every n-th pixel) and stretched to
    0-255 between its 1st and 99.5th percentiles; non-finite pixels are black."""
    step = max(1, math.ceil(max(image.shape) / size))
    small = np.asarray(image[::step, ::step], dtype=np.float32)
    finite = np.isfinite(small)
    if not finite.any():
        return np.zeros(small.shape, dtype=np.uint8)
    low, high = np.percentile(small[finite], (_DARK, _BRIGHT))
    scale = 255.0 / (high - low) if high > low else 0.0
    stretched = np.clip((np.where(finite, small, low) - low) * scale, 0.0, 255.0)
    return stretched.astype(np.uint8)
