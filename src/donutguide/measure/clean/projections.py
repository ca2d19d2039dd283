"""From pixels to clean X and Y projections.

One pass gathers the sums (`donutguide.measure.clean.sums`); sharp defects and
excluded pixels are then taken out of the sums, and the sky and fixed patterns
found from the strip sums are subtracted. The frame itself is never modified.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property, partial

import numpy as np

from donutguide.errors import InputError
from donutguide.measure.clean.background import Found, axis_levels, shared_background
from donutguide.measure.clean.defects import Defects, find_defects, screen_candidates
from donutguide.measure.clean.sky import Sky, fit_sky
from donutguide.measure.clean.sums import PixelSums, pixel_sums
from donutguide.measure.options import MeasureOptions

__all__ = ["Projections", "project"]

_MAX_STRIPS = 16
_MIN_FINITE = 0.1
_MAX_BLOCKS = 16  # row sums over wide blocks are much cheaper than over narrow ones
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
    sky : Sky
        The fitted sky surface and the noise of one pixel.
    defects : int
        Pixels repaired as sharp defects.
    pixels : ndarray
        The pixels the sums came from (NaN set to the sky).
    level_x, level_y : ndarray
        Background beyond the sky surface (fixed pattern, residual sky) of one
        pixel along x and along y.
    fixed_pattern : bool
        Whether sharp patterns were taken out of ``level_x`` and ``level_y``.
    found : (Found or None, Found or None)
        Where a sharp feature or banding was taken out of ``level_x`` and of
        ``level_y``, what it was found from (only then may `shared_levels` differ
        from them; see `donutguide.measure.clean.background.axis_levels`).
    corrections : (rows, cols, excess)
        What was taken out of the sums at single pixels (defects, masked pixels).
    invalid : ndarray of int
        Flat indices of the NaN (or infinite) pixels.
    brightest : (float, int) or None
        The highest pixel value and how many pixels have it, when known from the
        search for defects (see `donutguide.measure.clean.sums.PixelSums`).
    """

    x: np.ndarray
    y: np.ndarray
    strips_x: np.ndarray
    strips_y: np.ndarray
    strip_height: int
    block_width: int
    noise_x: float
    noise_y: float
    sky: Sky
    defects: int
    pixels: np.ndarray
    level_x: np.ndarray
    level_y: np.ndarray
    corrections: tuple[np.ndarray, np.ndarray, np.ndarray]
    invalid: np.ndarray
    brightest: tuple[float, int] | None = None
    fixed_pattern: bool = True
    found: tuple[Found | None, Found | None] = (None, None)

    @cached_property
    def shared_levels(self) -> tuple[np.ndarray, np.ndarray]:
        """``level_x`` and ``level_y`` less what the strips do not all see (the stars' light
        in a crowded field's quartiles): the detector's pattern, for the pixels' fit."""
        return tuple(
            level if found is None else shared_background(found)  # None: nothing sharp
            for level, found in zip((self.level_x, self.level_y), self.found, strict=True)
        )


def _fill_nan(image: np.ndarray, sky: float) -> tuple[np.ndarray, np.ndarray]:
    """Return ``image`` with NaN pixels set to the sky, and their flat indices.

    A copy is made only when there are NaN pixels.

    Raises
    ------
    InputError
        When less than a tenth of the pixels are finite.
    """
    none = np.empty(0, dtype=np.int64)
    # NaN and inf carry into the column sums: half what a look at each pixel costs
    if image.dtype.kind != "f" or np.isfinite(np.add.reduce(image, axis=0)).all():
        return image, none
    bad = ~np.isfinite(image)
    if not bad.any():
        return image, none
    finite = image.size - np.count_nonzero(bad)
    if finite < _MIN_FINITE * image.size:
        msg = (
            f"only {finite} of the {image.size} pixels are finite (the rest NaN or inf): "
            f"at least {_MIN_FINITE:.0%} must be"
        )
        raise InputError(msg)
    filled = image.copy()  # half what np.where costs when few pixels are bad
    filled[bad] = sky
    return filled, np.flatnonzero(bad)


def _subtract_at(target: np.ndarray, rows, cols, values) -> None:
    """``target[rows, cols] -= values``, repeated indices adding up (as ``np.subtract.at``)."""
    flat = rows * target.shape[1] + cols
    target -= np.bincount(flat, values, minlength=target.size).reshape(target.shape)


def _remove(sums: PixelSums, rows: np.ndarray, cols: np.ndarray, excess: np.ndarray) -> None:
    """Subtract ``excess`` at ``(rows, cols)`` from every sum (in place)."""
    if rows.size == 0:
        return
    width, height = sums.columns.size, sums.rows.size
    sums.columns[:] -= np.bincount(cols, excess, minlength=width)
    sums.rows[:] -= np.bincount(rows, excess, minlength=height)
    strip = rows // sums.strip_height
    inside = strip < sums.strips.shape[0]
    _subtract_at(sums.strips, strip[inside], cols[inside], excess[inside])
    block = cols // sums.block_width
    inside = block < sums.blocks.shape[1]
    _subtract_at(sums.blocks, rows[inside], block[inside], excess[inside])


def _excluded_excess(image, excluded, sky: Sky, defects: Defects):
    """Excess over the sky of excluded pixels, and the defects not among them."""
    rows, cols = excluded
    excess = image[rows, cols].astype(np.float64) - sky.at(rows, cols)
    if len(defects):
        width = image.shape[1]
        keep = ~np.isin(defects.rows * width + defects.cols, rows * width + cols)
        defects = Defects(defects.rows[keep], defects.cols[keep], defects.excess[keep])
    return (rows, cols, excess), defects


def _corrections(image, candidates, sky, options: MeasureOptions, excluded):
    """The pixels to take out of the sums (defects found, masked pixels) as (rows, cols,
    excess above the sky), and the defects found (none when repair is off)."""
    defects = Defects.none()
    if options.repair_defects:
        defects = find_defects(
            image, candidates, sky=sky, sharpness=options.defect_sharpness, screened=True
        )
    corrections = (defects.rows, defects.cols, defects.excess)
    if excluded is not None and excluded[0].size:
        masked, defects = _excluded_excess(image, excluded, sky, defects)
        corrections = tuple(
            np.concatenate(pair)
            for pair in zip(masked, (defects.rows, defects.cols, defects.excess), strict=True)
        )
    return corrections, defects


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
    sky = fit_sky(image)
    image, invalid = _fill_nan(image, sky.level)
    threshold = screen = None
    if options.repair_defects:
        threshold = sky.level + options.defect_threshold * sky.noise
        screen = partial(screen_candidates, sky=sky, sharpness=options.defect_sharpness)
    sums = pixel_sums(
        image,
        n_strips=max(1, min(_MAX_STRIPS, height // _MIN_STRIP)),
        n_blocks=max(1, min(_MAX_BLOCKS, width // _MIN_STRIP)),
        threshold=threshold,
        screen=screen,
    )
    corrections, defects = _corrections(image, sums.candidates, sky, options, excluded)
    _remove(sums, *corrections)
    strips_x = sums.strips - sky.strip_sums(0, sums.strip_height, sums.strips.shape[0])
    strips_y = sums.blocks.T - sky.strip_sums(1, sums.block_width, sums.blocks.shape[1])
    level_x, found_x = axis_levels(strips_x, sums.strip_height, sky.noise, options.fixed_pattern)
    level_y, found_y = axis_levels(strips_y, sums.block_width, sky.noise, options.fixed_pattern)
    return Projections(
        x=sums.columns - sky.sums(0) - level_x * height,
        y=sums.rows - sky.sums(1) - level_y * width,
        strips_x=strips_x - level_x * sums.strip_height,
        strips_y=strips_y - level_y * sums.block_width,
        strip_height=sums.strip_height,
        block_width=sums.block_width,
        noise_x=sky.noise * np.sqrt(height),
        noise_y=sky.noise * np.sqrt(width),
        sky=sky,
        defects=len(defects),
        pixels=image,
        level_x=level_x,
        level_y=level_y,
        corrections=corrections,
        invalid=invalid,
        brightest=sums.brightest,
        fixed_pattern=options.fixed_pattern,
        found=(found_x, found_y),
    )
