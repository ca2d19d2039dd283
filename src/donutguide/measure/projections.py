"""From pixels to clean X and Y projections.

One pass gathers the sums (`donutguide.measure.sums`); sharp defects and
excluded pixels are then taken out of the sums, and the sky and fixed patterns
found from the strip sums are subtracted. The frame itself is never modified.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from donutguide.measure.background import axis_background
from donutguide.measure.defects import Defects, find_defects
from donutguide.measure.options import MeasureOptions
from donutguide.measure.sums import PixelSums, pixel_sums, sample_sky

__all__ = ["Projections", "project"]

_MAX_STRIPS = 16
_MIN_STRIP = 16


@dataclass(frozen=True)
class Projections:
    """Background-subtracted projections of one frame and their noise.

    Attributes
    ----------
    x : ndarray
        Sum over rows for each column (length = width).
    y : ndarray
        Sum over columns for each row (length = height).
    strips_x : ndarray, shape (n_strips, width)
        ``x`` of each horizontal strip of ``strip_height`` rows.
    strips_y : ndarray, shape (n_blocks, height)
        ``y`` of each vertical block of ``block_width`` columns.
    noise_x, noise_y : float
        Noise of one element of ``x`` and of ``y``.
    sky, noise : float
        Sky level and noise of one pixel.
    defects : int
        Pixels repaired as sharp defects.
    """

    x: np.ndarray
    y: np.ndarray
    strips_x: np.ndarray
    strips_y: np.ndarray
    strip_height: int
    block_width: int
    noise_x: float
    noise_y: float
    sky: float
    noise: float
    defects: int


def _fill_nan(image: np.ndarray, sky: float) -> np.ndarray:
    """Return ``image`` with NaN pixels set to the sky (a copy only if needed)."""
    if image.dtype.kind != "f":
        return image
    bad = ~np.isfinite(image)
    if not bad.any():
        return image
    return np.where(bad, sky, image)


def _remove(sums: PixelSums, rows: np.ndarray, cols: np.ndarray, excess: np.ndarray) -> None:
    """Subtract ``excess`` at ``(rows, cols)`` from every sum (in place)."""
    if rows.size == 0:
        return
    width, height = sums.columns.size, sums.rows.size
    sums.columns[:] -= np.bincount(cols, excess, minlength=width)
    sums.rows[:] -= np.bincount(rows, excess, minlength=height)
    strip = rows // sums.strip_height
    inside = strip < sums.strips.shape[0]
    np.subtract.at(sums.strips, (strip[inside], cols[inside]), excess[inside])
    block = cols // sums.block_width
    inside = block < sums.blocks.shape[1]
    np.subtract.at(sums.blocks, (rows[inside], block[inside]), excess[inside])


def _excluded_excess(image, excluded, sky, defects: Defects):
    """Excess over the sky of excluded pixels, and the defects not among them."""
    rows, cols = excluded
    excess = image[rows, cols].astype(np.float64) - sky
    if len(defects):
        width = image.shape[1]
        keep = ~np.isin(defects.rows * width + defects.cols, rows * width + cols)
        defects = Defects(defects.rows[keep], defects.cols[keep], defects.excess[keep])
    return (rows, cols, excess), defects


def project(
    image: np.ndarray,
    options: MeasureOptions,
    excluded: tuple[np.ndarray, np.ndarray] | None = None,
) -> Projections:
    """Return the clean projections of ``image``.

    Parameters
    ----------
    image : ndarray, shape (height, width)
        The pixels to use, any real dtype; NaN pixels are treated as excluded.
    options : MeasureOptions
        Defect repair and fixed-pattern settings.
    excluded : (rows, cols) or None
        Pixels to leave out (a user mask), as index arrays into ``image``.
    """
    height, width = image.shape
    sky, noise = sample_sky(image)
    image = _fill_nan(image, sky)
    threshold = sky + options.defect_threshold * noise if options.repair_defects else None
    sums = pixel_sums(
        image,
        n_strips=max(1, min(_MAX_STRIPS, height // _MIN_STRIP)),
        n_blocks=max(1, min(_MAX_STRIPS, width // _MIN_STRIP)),
        threshold=threshold,
    )
    defects = Defects.none()
    if threshold is not None:
        defects = find_defects(
            image, sums.candidates, sky=sky, noise=noise, sharpness=options.defect_sharpness
        )
    if excluded is not None and excluded[0].size:
        masked, defects = _excluded_excess(image, excluded, sky, defects)
        _remove(sums, *masked)
    _remove(sums, defects.rows, defects.cols, defects.excess)
    level_x = axis_background(sums.strips, sums.strip_height, sky, options.fixed_pattern)
    level_y = axis_background(sums.blocks.T, sums.block_width, sky, options.fixed_pattern)
    return Projections(
        x=sums.columns - level_x * height,
        y=sums.rows - level_y * width,
        strips_x=sums.strips - level_x * sums.strip_height,
        strips_y=sums.blocks.T - level_y * sums.block_width,
        strip_height=sums.strip_height,
        block_width=sums.block_width,
        noise_x=noise * np.sqrt(height),
        noise_y=noise * np.sqrt(width),
        sky=sky,
        noise=noise,
        defects=len(defects),
    )
