"""Projections of the common sky: what reference and frame both saw.

Once the whole-pixel shift is known, each projection is remade from the rows
(for x) or columns (for y) that both frames cover, and cut to the columns (or
rows) they both cover. A star then lies in both or in neither, and is cut the
same way at the edges: nothing enters or leaves to pull the peak. Only the rows
and columns outside the overlap are read again, so small shifts cost little.
"""

from __future__ import annotations

import numpy as np

from donutguide.measure.projections import Projections

__all__ = ["common_projections", "overlap"]


def overlap(length: int, shift: int) -> tuple[slice, slice]:
    """Index ranges of the reference and of the frame that see the same sky.

    A star at ``i`` in the reference sits at ``i + shift`` in the frame.
    """
    low, high = max(0, -shift), min(length, length - shift)
    return slice(low, high), slice(low + shift, high + shift)


def _outside(projections: Projections, keep: slice, axis: int) -> np.ndarray:
    """Background-subtracted sums of the rows (axis 0) or columns (axis 1) outside ``keep``."""
    pixels = projections.pixels if axis == 0 else projections.pixels.T
    level = projections.level_x if axis == 0 else projections.level_y
    total = np.zeros(pixels.shape[1])
    for start, stop in ((0, keep.start), (keep.stop, pixels.shape[0])):
        if stop > start:
            part = pixels[start:stop]
            total += part.sum(axis=0, dtype=np.float64) - (stop - start) * level
            total -= projections.sky.sums(axis, start, stop)
    rows, cols, excess = projections.corrections
    along, across = (rows, cols) if axis == 0 else (cols, rows)
    out = (along < keep.start) | (along >= keep.stop)
    if np.any(out):
        total -= np.bincount(across[out], excess[out], minlength=total.size)
    return total


def common_projections(reference: Projections, frame: Projections, shift_x: int, shift_y: int):
    """X and Y projections of reference and frame over the rows (columns) both cover.

    Returns
    -------
    (x_reference, x_frame, cols_reference, cols_frame), (y_reference, y_frame, rows_reference,
    rows_frame)
        Full-length projections, and the slices of each that see the same sky
        (up to the sub-pixel part of the shift).
    """
    height, width = reference.pixels.shape
    rows_reference, rows_frame = overlap(height, shift_y)
    cols_reference, cols_frame = overlap(width, shift_x)
    x_reference = reference.x - _outside(reference, rows_reference, 0)
    x_frame = frame.x - _outside(frame, rows_frame, 0)
    y_reference = reference.y - _outside(reference, cols_reference, 1)
    y_frame = frame.y - _outside(frame, cols_frame, 1)
    return (
        (x_reference, x_frame, cols_reference, cols_frame),
        (y_reference, y_frame, rows_reference, rows_frame),
    )
