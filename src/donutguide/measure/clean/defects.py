"""Sharp defects: pixels brighter than any star can make them.

A cosmic ray or a hot pixel stands far above the third
brightest of its eight neighbours; even an under-sampled star (FWHM 1 px) stays
below about 6.5 times it, and a star centred on a pixel corner has three bright
neighbours. Only the few pixels above a threshold are examined, so the cost is
in proportion to the number of bright pixels, not to the frame. On the outermost
rows and columns the missing neighbours are mirrored from inside.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from donutguide.measure.clean.sky import Sky

__all__ = ["Defects", "find_defects", "screen_candidates"]

_LINE = 8  # a line is a column (row) with more sharp pixels than this and a quarter of its length
_ALONG_COLUMN = [1, 6]  # the neighbours above and below in _OFFSETS
_ALONG_ROW = [3, 4]  # left and right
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


def screen_candidates(
    image: np.ndarray, candidates: np.ndarray, *, sky: Sky, sharpness: float
) -> np.ndarray:
    """Which candidates may be defects, from a cheap first look (see `_may_be_sharp`).

    Meant to be made where the pixels are at hand (`donutguide.measure.clean.sums`
    screens each band of the frame as it finds its bright pixels). Candidates
    on the outermost rows and columns always pass.
    """
    height, width = image.shape
    if height < 3 or width < 3:
        return np.ones(candidates.size, dtype=bool)
    rows, cols = _position(candidates, width)
    inner = _off_edge(rows, cols, image.shape)
    return ~inner | _may_be_sharp(image, candidates, inner, sky, sharpness)


def find_defects(
    image: np.ndarray,
    candidates: np.ndarray,
    *,
    sky: Sky,
    sharpness: float,
    screened: bool = False,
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
    screened : bool
        Whether the candidates are those that `screen_candidates` kept.
    """
    height, width = image.shape
    if candidates.size == 0 or height < 3 or width < 3:
        return Defects.none()
    rows, cols = _position(candidates, width)
    inner = _off_edge(rows, cols, image.shape)
    edge = ~inner
    if not screened:
        inner &= _may_be_sharp(image, candidates, inner, sky, sharpness)
    order = np.concatenate((np.flatnonzero(inner), np.flatnonzero(edge)))
    rows, cols = rows[order], cols[order]
    values, around = _gather(image, rows, cols, int(inner.sum()))
    local = sky.at(rows, cols)
    sharp, excess = _sharp(values, around, local, sky.noise, sharpness)
    column, row = _in_lines(rows, cols, sharp, image.shape)
    if column.any() or row.any():
        # beside a hot line, the line's pixels are not neighbours to compare with
        beside = _on_lines(rows, cols, column, row, image.shape)
        off_line = np.where(beside, -np.inf, around)
        sharp, excess = _sharp(values, off_line, local, sky.noise, sharpness)
        for in_line, along in ((column, _ALONG_COLUMN), (row, _ALONG_ROW)):
            # on a hot line, a pixel is a defect only if it stands out of the line
            # as a defect stands out of the sky (star light on the line does not)
            level = around[:, along].mean(axis=1)
            others = np.sort(np.where(_LINE_MASKS[along[0]], -np.inf, around), axis=1)
            third = np.maximum(others[:, -3] - local, sky.noise)
            sharp = np.where(in_line, (values - level) > sharpness * third, sharp)
            excess = np.where(in_line, values - level, excess)
    return Defects(rows[sharp], cols[sharp], excess[sharp])


def _gather(image, rows, cols, n_inner: int) -> tuple[np.ndarray, np.ndarray]:
    """Values and 8 neighbours of pixels, the first ``n_inner`` off the outermost lines."""
    values = np.empty(rows.size)
    around = np.empty((rows.size, len(_OFFSETS)))
    _gather_inner(image, rows[:n_inner], cols[:n_inner], values[:n_inner], around[:n_inner])
    if n_inner < rows.size:
        _gather_edge(image, rows[n_inner:], cols[n_inner:], values[n_inner:], around[n_inner:])
    return values, around


def _position(candidates: np.ndarray, width: int) -> tuple[np.ndarray, np.ndarray]:
    """Rows and columns of flat indices (``np.divmod`` costs several times more)."""
    rows = candidates // width
    return rows, candidates - rows * width


def _off_edge(rows: np.ndarray, cols: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Whether each pixel is off the outermost rows and columns."""
    height, width = shape
    return (rows > 0) & (rows < height - 1) & (cols > 0) & (cols < width - 1)


def _line_mask(along: list[int]) -> np.ndarray:
    mask = np.zeros(8, dtype=bool)
    mask[along] = True
    return mask


_LINE_MASKS = {_ALONG_COLUMN[0]: _line_mask(_ALONG_COLUMN), _ALONG_ROW[0]: _line_mask(_ALONG_ROW)}


def _may_be_sharp(image, candidates, inner, sky: Sky, sharpness: float) -> np.ndarray:
    """A cheap first look at 4 neighbours: a defect has at most 2 of them bright.

    Star cores, most of the candidates in a rich field, fail here and are not
    gathered further. The sky's median level stands in for the local sky.
    ``candidates`` are flat indices, ``inner`` says which are off the outermost
    rows and columns.
    """
    if not image.flags.c_contiguous:
        return inner.copy()
    width = image.shape[1]
    flat = image.ravel()
    at = candidates[inner]
    values = flat[at].astype(np.float64)
    bar = sky.level + (values - sky.level) / sharpness
    bright = np.zeros(at.size, dtype=np.int8)
    for step in (-width, width, -1, 1):
        bright += flat[at + step] > bar
    keep = np.zeros(candidates.size, dtype=bool)
    keep[inner] = bright <= 2
    return keep


def _sharp(values, around, local, noise, sharpness):
    """Which pixels beat their third brightest neighbour, and their excess.

    Neighbours set to -inf do not count; the excess is over the median of the
    others.
    """
    ordered = np.sort(around, axis=1)
    third = np.maximum(ordered[:, -3] - local, noise)
    sharp = (values - local) > sharpness * third
    counted = np.isfinite(ordered)
    if counted.all():  # the common case, without the per-row counting
        k = around.shape[1]
        return sharp, values - 0.5 * (ordered[:, (k - 1) // 2] + ordered[:, k // 2])
    n = counted.sum(axis=1)
    first = around.shape[1] - n
    middle = first + (n - 1) // 2
    upper = first + n // 2
    index = np.arange(values.size)
    median = 0.5 * (ordered[index, middle] + ordered[index, upper])
    return sharp, values - median


def _on_lines(rows, cols, column, row, shape) -> np.ndarray:
    """For each candidate and neighbour, whether the neighbour lies on a hot line."""
    height, width = shape
    hot_cols = np.zeros(width, dtype=bool)
    hot_cols[cols[column]] = True
    hot_rows = np.zeros(height, dtype=bool)
    hot_rows[rows[row]] = True
    beside = np.zeros((rows.size, len(_OFFSETS)), dtype=bool)
    for k, (dy, dx) in enumerate(_OFFSETS):
        beside[:, k] = hot_cols[np.clip(cols + dx, 0, width - 1)] & (dx != 0)
        beside[:, k] |= hot_rows[np.clip(rows + dy, 0, height - 1)] & (dy != 0)
    return beside


def _in_lines(rows, cols, sharp, shape) -> tuple[np.ndarray, np.ndarray]:
    """Which candidates lie on a column, and which on a row, of many sharp pixels.

    Hot or bad lines are the same in every frame and are left to the
    fixed-pattern removal; repairing only the pixels that look sharp in one
    frame (stars move over the line) would leave a different remnant in each.
    """
    height, width = shape
    per_column = np.bincount(cols[sharp], minlength=width)
    per_row = np.bincount(rows[sharp], minlength=height)
    return per_column[cols] > max(_LINE, height // 4), per_row[rows] > max(_LINE, width // 4)


def _gather_inner(image, rows, cols, values, around) -> None:
    """Values and 8 neighbours of pixels off the outermost rows and columns."""
    if image.flags.c_contiguous:
        width = image.shape[1]
        flat = image.ravel()
        index = rows * width + cols
        values[:] = flat[index]
        for k, (dy, dx) in enumerate(_OFFSETS):
            around[:, k] = flat[index + (dy * width + dx)]
    else:
        values[:] = image[rows, cols]
        for k, (dy, dx) in enumerate(_OFFSETS):
            around[:, k] = image[rows + dy, cols + dx]


def _gather_edge(image, rows, cols, values, around) -> None:
    """The same on the outermost rows and columns, neighbours mirrored inside."""
    height, width = image.shape
    values[:] = image[rows, cols]
    for k, (dy, dx) in enumerate(_OFFSETS):
        r, c = rows + dy, cols + dx
        r = np.where((r < 0) | (r >= height), rows - dy, r)
        c = np.where((c < 0) | (c >= width), cols - dx, c)
        around[:, k] = image[r, c]
