"""Sharp defects: pixels brighter than any star can make them.

A cosmic ray, a hot pixel or a one-pixel bleed trail stands far above the third
brightest of its eight neighbours; even an under-sampled star (FWHM 1 px) stays
below about 6.5 times it, and a star centred on a pixel corner has three bright
neighbours. Only the few pixels above a threshold are examined, so the cost is
in proportion to the number of bright pixels, not to the frame. Pixels on the
outermost row or column are not examined.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from donutguide.measure.sky import Sky

__all__ = ["Defects", "find_defects"]

_OFFSETS = ((-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1))


@dataclass(frozen=True)
class Defects:
    """Defective pixels and how much each adds above its neighbours.

    Attributes
    ----------
    rows, cols : ndarray of int
        Position of each defective pixel.
    excess : ndarray of float
        Its value minus the median of its eight neighbours: what must be taken
        out of the projections.
    """

    rows: np.ndarray
    cols: np.ndarray
    excess: np.ndarray

    @classmethod
    def none(cls) -> Defects:
        """Return an empty set of defects."""
        empty = np.empty(0, dtype=np.int64)
        return cls(empty, empty, np.empty(0))

    def __len__(self) -> int:
        return int(self.rows.size)


def find_defects(
    image: np.ndarray, candidates: np.ndarray, *, sky: Sky, sharpness: float
) -> Defects:
    """Return the candidates that are sharper than a star.

    Parameters
    ----------
    image : ndarray, shape (height, width)
        The pixels.
    candidates : ndarray of int
        Flat indices of pixels above the detection threshold.
    sky : Sky
        Sky surface and noise of the image.
    sharpness : float
        Ratio, above the sky, of a defect to its third brightest neighbour.
    """
    height, width = image.shape
    if candidates.size == 0 or height < 3 or width < 3:
        return Defects.none()
    rows, cols = np.divmod(candidates, width)
    inner = (rows > 0) & (rows < height - 1) & (cols > 0) & (cols < width - 1)
    rows, cols = rows[inner], cols[inner]
    around = np.empty((rows.size, len(_OFFSETS)))
    if image.flags.c_contiguous:
        flat = image.ravel()
        index = rows * width + cols
        values = flat[index].astype(np.float64)
        for k, (dy, dx) in enumerate(_OFFSETS):
            around[:, k] = flat[index + (dy * width + dx)]
    else:
        values = image[rows, cols].astype(np.float64)
        for k, (dy, dx) in enumerate(_OFFSETS):
            around[:, k] = image[rows + dy, cols + dx]
    around.sort(axis=1)
    local = sky.at(rows, cols)
    third = np.maximum(around[:, -3] - local, sky.noise)
    sharp = (values - local) > sharpness * third
    median = 0.5 * (around[:, 3] + around[:, 4])
    return Defects(rows[sharp], cols[sharp], (values - median)[sharp])
