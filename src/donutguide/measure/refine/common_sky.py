"""Projections of the common sky: what reference and frame both saw.

Once the shift is roughly known, each projection is remade from the rows (for
x) or columns (for y) that both frames cover, the boundary row in part, and cut
to the columns (or rows) they both cover. A star then lies in both or in
neither, and is cut the same way at the edges: nothing enters or leaves to pull
the peak. Only the rows and columns outside the overlap are read again, so
small shifts cost little.
"""

from __future__ import annotations

from dataclasses import replace
from functools import lru_cache

import numpy as np

from donutguide.measure.clean.projections import Projections
from donutguide.measure.coarse.correlate import AxisMatch, AxisReference
from donutguide.measure.coarse.subpixel import fourier_shift
from donutguide.measure.options import MeasureOptions

__all__ = ["common_projections", "coverage", "overlap", "refine_on_common_sky"]

_REFINE_LAGS = 2
_REFINE_EDGE = 8
_REFINE_STEPS = 2
_REFINE_TOLERANCE = 0.02  # px: a cut this far off changes the result by < 1e-3 px


def overlap(length: int, shift: int) -> tuple[slice, slice]:
    """Index ranges of the reference and of the frame that see the same sky.

    A star at ``i`` in the reference sits at ``i + shift`` in the frame.
    """
    low, high = max(0, -shift), min(length, length - shift)
    return slice(low, high), slice(low + shift, high + shift)


def coverage(length: int, low: float, high: float) -> np.ndarray:
    """Weight of each row (or column) inside ``[low, high)``: 1, 0, or the part inside."""
    index = _index(length)
    return np.clip(np.minimum(index + 1.0, high) - np.maximum(index, low), 0.0, 1.0)


@lru_cache(maxsize=8)
def _index(length: int) -> np.ndarray:
    index = np.arange(length, dtype=float)
    index.flags.writeable = False
    return index


def _outside(projections: Projections, weight: np.ndarray, axis: int) -> np.ndarray:
    """What the rows (axis 0) or columns (axis 1) weighted below 1 add to the projection.

    Background-subtracted and corrected for repaired pixels, times ``1 - weight``.
    """
    pixels = projections.pixels if axis == 0 else projections.pixels.T
    level = projections.level_x if axis == 0 else projections.level_y
    missing = 1.0 - weight
    lines = np.flatnonzero(missing > 0)
    total = np.zeros(pixels.shape[1])
    if lines.size:
        part = missing[lines]
        # einsum rather than @: OpenBLAS would run the wider products on threads
        total += np.einsum("l,lp->p", part, pixels[lines].astype(np.float64))
        total -= part.sum() * level
        total -= projections.sky.weighted_line_sums(axis, lines, part)
    rows, cols, excess = projections.corrections
    along, across = (rows, cols) if axis == 0 else (cols, rows)
    out = missing[along] > 0
    if np.any(out):
        total -= np.bincount(across[out], excess[out] * missing[along[out]], minlength=total.size)
    return total


def common_projections(reference: Projections, frame: Projections, shift_x: float, shift_y: float):
    """X and Y projections of reference and frame over the sky both cover.

    Rows (for x) and columns (for y) are kept where both frames see them, the
    boundary one in part, as the sub-pixel shift says. Along each projection the
    cut is at whole pixels, at the rounded shift.

    Returns
    -------
    (x_reference, x_frame, cols_reference, cols_frame), (y_reference, y_frame, rows_reference,
    rows_frame)
        Full-length projections, and the slices of each that see the same sky.
    """
    height, width = reference.pixels.shape
    projections = []
    for axis, across, shift_across, length, shift_along in (
        (0, height, shift_y, width, shift_x),
        (1, width, shift_x, height, shift_y),
    ):
        low, high = max(0.0, -shift_across), min(float(across), across - shift_across)
        reference_weight = coverage(across, low, high)
        frame_weight = coverage(across, low + shift_across, high + shift_across)
        along = reference.x if axis == 0 else reference.y
        frame_along = frame.x if axis == 0 else frame.y
        seen_reference, seen_frame = overlap(length, int(np.rint(shift_along)))
        projections.append(
            (
                along - _outside(reference, reference_weight, axis),
                frame_along - _outside(frame, frame_weight, axis),
                seen_reference,
                seen_frame,
            )
        )
    return projections[0], projections[1]


def refine_on_common_sky(
    reference: Projections, frame: Projections, start, options: MeasureOptions
) -> tuple[AxisMatch, AxisMatch]:
    """Sub-pixel shifts (x, y) from the projections of the sky both frames cover.

    Each round cuts both frames to their common sky at the current shift:
    across each projection by weighting the boundary rows (columns), along
    it by moving the frame's projection back by the sub-pixel part before
    cutting at whole pixels. A star cut by the edge of the overlap is then
    cut the same way in both. From a good first guess (``start``) one round is
    enough; a second is made when the first moved the shift by more than a little.
    """
    shift = [float(start[0]), float(start[1])]
    noise = (reference.sky.noise, frame.sky.noise)
    matches = [None, None]
    for _ in range(_REFINE_STEPS):
        both = common_projections(reference, frame, *shift)
        steps = []
        for axis, (ours, projection, seen_reference, seen_frame) in enumerate(both):
            other = both[1 - axis][2]
            across = other.stop - other.start
            whole = int(np.rint(shift[axis]))
            if shift[axis] != whole:
                projection = fourier_shift(projection, whole - shift[axis])
            cut = AxisReference(
                ours[seen_reference],
                noise[0] * np.sqrt(across),
                _REFINE_LAGS,
                options.estimator,
                options.lowpass,
                edge=_REFINE_EDGE,
                search=False,
            )
            match = cut.refine_near_zero(projection[seen_frame], noise[1] * np.sqrt(across))
            if not np.isfinite(match.shift):
                return match, match
            shift[axis] += match.shift
            matches[axis] = match
            steps.append(abs(match.shift))
        if max(steps) < _REFINE_TOLERANCE:
            break
    return tuple(replace(m, shift=s) for m, s in zip(matches, shift, strict=True))
