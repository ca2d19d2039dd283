"""A frame's starlight: its pixels less the sky, the fixed pattern and the defects.

What the stages after the projections compare (the match by stars, the 2-D match,
the pixels' tiles) is the frame's starlight, and the noise: the pixels less the
fitted sky surface (`sky`) and the detector's pattern that both halves of the
strips see (`Projections.shared_levels`), the sharp defects and masked pixels
taken out (`defects`). It is made from what cleaning the projections found, for the
whole frame (`starlight`) or only for patches of it (`starlight_patches`); also
which pixels of the patches not to use (`bad_patches`) and from what level a pixel
may be saturated (`saturation`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from donutguide.measure.clean.projections import Projections

__all__ = ["Patches", "bad_patches", "saturation", "starlight", "starlight_patches"]

_BAD_REACH = 2  # px: pixels this close to a defect or a masked pixel are left out
_PLATEAU = 3  # pixels at the frame's highest value that show it saturated
_SATURATED_SIGMAS = 50.0  # and that highest value is this far above the sky, at least
_LINEAR = 0.9  # of the saturation level above the sky: above it, a pixel is not trusted
_DENSE = 64  # with more bad pixels than one in this many, they are found in a frame-sized image


@dataclass(frozen=True)
class Patches:
    """Square patches of a frame: top-left corners (tile less its margin) and side."""

    rows: np.ndarray
    cols: np.ndarray
    size: int

    def of(self, image: np.ndarray, dy=0, dx=0) -> np.ndarray:
        """The patches of ``image`` moved by whole pixels (dx, dy): (n, size, size).

        ``dx`` and ``dy`` are one offset for all patches or one for each.
        """
        windows = sliding_window_view(image, (self.size, self.size))
        return windows[self.rows + dy, self.cols + dx]

    def subset(self, keep: np.ndarray) -> Patches:
        """The patches where ``keep`` is True."""
        return Patches(self.rows[keep], self.cols[keep], self.size)


def saturation(projections: Projections) -> float:
    """Level above the sky (clean units) from which pixels may be saturated (inf: none).

    A frame is taken to saturate when several pixels share its highest value far
    above the sky, as clipped pixels do; from 90 % of that level up, a detector is
    not trusted to be linear.
    """
    sky = projections.sky
    top, count = _highest(projections, sky.level + _SATURATED_SIGMAS * sky.noise)
    if not top - sky.level > _SATURATED_SIGMAS * sky.noise or count < _PLATEAU:
        return float("inf")
    return _LINEAR * (top - sky.level)


def _highest(projections: Projections, far: float) -> tuple[float, int]:
    """The frame's highest pixel value and how many pixels have it.

    Known from the search for defects when a pixel beat its threshold or when
    that threshold is not above ``far`` (then no pixel is); else looked for.
    """
    if projections.brightest is not None:
        top, count = projections.brightest
        if count > 0 or not top > far:
            return top, count
    pixels = projections.pixels
    top = pixels.max()
    return float(top), int(np.count_nonzero(pixels == top))


def _inside(patches: Patches, rows: np.ndarray, cols: np.ndarray):
    """Each (patch, point) pair where a pixel ``(rows, cols)`` lies in a patch.

    Returns ``(patch, i, j, point)``: the patch's index, the pixel's row and
    column in it, and the point's index. Patches may overlap, so one pixel may be
    in several. The patches are sorted by their top row; each point is paired
    with those whose rows hold it, then kept where their columns do too.
    """
    order = np.argsort(patches.rows, kind="stable")
    tops = patches.rows[order]
    first = np.searchsorted(tops, rows - patches.size, side="right")
    counts = np.searchsorted(tops, rows, side="right") - first
    point = np.repeat(np.arange(rows.size), counts)
    within = np.arange(point.size) - np.repeat(np.cumsum(counts) - counts, counts)
    patch = order[first[point] + within]
    i, j = rows[point] - patches.rows[patch], cols[point] - patches.cols[patch]
    keep = (j >= 0) & (j < patches.size)
    return patch[keep], i[keep], j[keep], point[keep]


def _dense(shape: tuple[int, int], points: int) -> bool:
    """Whether so many points are better put in a frame-sized image than paired."""
    return points * _DENSE > shape[0] * shape[1]


def bad_patches(projections: Projections, patches: Patches) -> np.ndarray | None:
    """Pixels of each patch not to use: defects, masked, NaN and those near them.

    A pixel is bad within ``_BAD_REACH`` steps (along rows and columns) of a
    defect, a masked or a NaN pixel, as a binary dilation of the frame's bad
    pixels would make it. Returns (n, size, size) booleans, or None when no
    patch holds a bad pixel.
    """
    rows, cols, _ = projections.corrections
    if projections.invalid.size:
        nan_rows, nan_cols = np.divmod(projections.invalid, projections.pixels.shape[1])
        rows, cols = np.concatenate((rows, nan_rows)), np.concatenate((cols, nan_cols))
    if rows.size == 0 or patches.rows.size == 0:
        return None
    reach = _BAD_REACH
    wide = Patches(patches.rows - reach, patches.cols - reach, patches.size + 2 * reach)
    shape = projections.pixels.shape
    if _dense(shape, rows.size):
        frame = np.zeros((shape[0] + 2 * reach, shape[1] + 2 * reach), dtype=bool)
        frame[rows + reach, cols + reach] = True
        bad = _grown(wide.of(frame, reach, reach), reach)[:, reach:-reach, reach:-reach]
        return bad if bad.any() else None
    patch, i, j, _ = _inside(wide, rows, cols)
    if patch.size == 0:
        return None
    # few bad pixels: each marks the pixels within reach of it (a diamond), in its patch
    di, dj = _DIAMOND[reach]
    patch, i, j = patch[:, None], i[:, None] + di - reach, j[:, None] + dj - reach
    inside = (i >= 0) & (i < patches.size) & (j >= 0) & (j < patches.size)
    if not inside.any():
        return None
    bad = np.zeros((patches.rows.size, patches.size, patches.size), dtype=bool)
    bad[np.broadcast_to(patch, i.shape)[inside], i[inside], j[inside]] = True
    return bad


def _diamond(steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Row and column offsets within ``steps`` steps along rows and columns of a pixel."""
    di, dj = np.mgrid[-steps : steps + 1, -steps : steps + 1]
    near = np.abs(di) + np.abs(dj) <= steps
    return di[near], dj[near]


_DIAMOND = {_BAD_REACH: _diamond(_BAD_REACH)}


def _grown(bad: np.ndarray, steps: int) -> np.ndarray:
    """``bad`` (n, a, b) grown by ``steps`` along rows and columns, within each patch.

    As a binary dilation by a cross ``steps`` times (a diamond), for a fraction of
    its cost on small patches.
    """
    for _ in range(steps):
        grown = bad.copy()
        grown[:, 1:, :] |= bad[:, :-1, :]
        grown[:, :-1, :] |= bad[:, 1:, :]
        grown[:, :, 1:] |= bad[:, :, :-1]
        grown[:, :, :-1] |= bad[:, :, 1:]
        bad = grown
    return bad


def starlight(projections: Projections) -> np.ndarray:
    """The whole frame's starlight: its pixels less the sky surface and the fixed pattern,
    defects repaired."""
    height, width = projections.pixels.shape
    block = projections.pixels[None].astype(np.float64)
    return _cleaned(projections, block, np.arange(height)[None, :], np.arange(width)[None, :])[0]


def starlight_patches(
    projections: Projections,
    patches: Patches,
    dy=0,
    dx=0,
    *,
    shared: bool = True,
    dtype=np.float64,
) -> np.ndarray:
    """The starlight of patches of the frame's pixels moved by whole pixels (dx, dy).

    ``dx`` and ``dy`` are one offset for all patches or one for each. Only the
    patches' pixels are read. ``shared``: only the pattern both halves of the strips
    see is taken out (`Projections.shared_levels`, as for the whole frame); else all
    the background the projections took out (`Projections.level_x`, ``level_y``).
    ``dtype``: of the patches returned (the cleaning is reckoned in float64).
    """
    block = patches.of(projections.pixels, dy, dx).astype(dtype)
    span = np.arange(patches.size)
    rows, cols = (patches.rows + dy)[:, None] + span, (patches.cols + dx)[:, None] + span
    return _cleaned(projections, block, rows, cols, shared)


def _cleaned(projections: Projections, block, row_index, col_index, shared=True) -> np.ndarray:
    """``block`` (n, a, b), at rows ``row_index[k]`` by columns ``col_index[k]``, cleaned."""
    level_x, level_y = (
        projections.shared_levels if shared else (projections.level_x, projections.level_y)
    )
    levels = (level_y[row_index], level_x[col_index])
    block -= projections.sky.on_grids(row_index, col_index, levels, dtype=block.dtype)
    defect_rows, defect_cols, excess = projections.corrections
    shape = projections.pixels.shape
    if _dense(shape, defect_rows.size):
        flat = defect_rows * shape[1] + defect_cols
        image = np.bincount(flat, excess, minlength=shape[0] * shape[1]).reshape(shape)
        block -= image[row_index[:, :, None], col_index[:, None, :]]
    elif defect_rows.size:
        height, width = block.shape[1:]
        tall = Patches(row_index[:, 0], col_index[:, 0], max(height, width))
        patch, i, j, point = _inside(tall, defect_rows, defect_cols)
        inside = (i < height) & (j < width)
        np.subtract.at(block, (patch[inside], i[inside], j[inside]), excess[point[inside]])
    return block
