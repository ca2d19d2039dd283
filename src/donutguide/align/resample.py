"""A frame resampled onto its reference's pixel grid, undoing a measured motion."""

from __future__ import annotations

import numpy as np
from scipy.ndimage import affine_transform

from donutguide.align.motion import Similarity
from donutguide.measure import shift_image

__all__ = ["aligned_pixels", "covered"]

_SWAP = np.array([[0, 1], [1, 0]])  # (x, y) <-> numpy's (row, column)


def covered(shape: tuple[int, int], similarity: Similarity) -> np.ndarray:
    """True where an output pixel lies inside the input frame."""
    height, width = shape
    rows, columns = np.mgrid[0:height, 0:width]
    points = np.vstack([columns.ravel(), rows.ravel()]).astype(float)
    fx, fy = similarity.matrix @ points + similarity.offset[:, None]
    edge = 1e-6  # a whole-pixel shift lands exactly on the last column
    inside = (fx >= -edge) & (fx <= width - 1 + edge) & (fy >= -edge) & (fy <= height - 1 + edge)
    return inside.reshape(shape)


def aligned_pixels(data: np.ndarray, similarity: Similarity) -> np.ndarray:
    """``data`` resampled onto the reference's grid; NaN where the frame has no sky.

    Output pixel ``p`` takes the frame's value at ``similarity.apply(p)``. A plain
    shift is band-limited (Fourier) interpolation; a turn or a change of scale is a
    cubic spline.
    """
    data = np.asarray(data, dtype=float)
    if similarity.is_shift:
        moved = shift_image(data, -similarity.x, -similarity.y)
    else:
        moved = affine_transform(
            data,
            _SWAP @ similarity.matrix @ _SWAP,
            offset=similarity.offset[::-1],
            order=3,
            mode="nearest",
        )
    moved[~covered(data.shape, similarity)] = np.nan
    return moved
