"""Tiles of a frame that carry starlight, cleaned, and moved by a sub-pixel shift.

The 2-D refinement (`donutguide.measure.pixels`) touches only these: the empty
sky between the stars holds no information on the shift. A tile is kept when the
energy of its 4x4 binned pixels stands clearly above what the noise gives, which
finds faint broad donuts as surely as bright compact stars.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import binary_dilation, correlate1d

from donutguide.measure.projections import Projections

__all__ = [
    "Patches",
    "bad_pixels",
    "clean_patches",
    "find_tiles",
    "margin",
    "moved",
    "moved_each",
    "noise_gains",
    "rms_width",
    "saturation",
    "smoothed_gradient",
]

TILE = 32  # px: tile side
_BIN = 4  # px: tiles are found from 4x4 binned sums
_FOUND_SIGMAS = 5.0  # a tile is kept when its binned energy stands this far above noise
_DYNAMIC_RANGE = 1e-8  # a tile with less than this of the brightest tile's energy is empty
_REACH = 4.0  # the smoothing kernel reaches this many sigmas
_BAD_REACH = 2  # px: pixels this close to a defect or a masked pixel are left out
_PLATEAU = 3  # pixels at the frame's highest value that show it saturated
_SATURATED_SIGMAS = 50.0  # and that highest value is this far above the sky, at least
_LINEAR = 0.9  # of the saturation level above the sky: above it, a pixel is not trusted


@dataclass(frozen=True)
class Patches:
    """Square patches of a frame: top-left corners (tile less its margin) and side."""

    rows: np.ndarray
    cols: np.ndarray
    size: int

    def of(self, image: np.ndarray, dy: int = 0, dx: int = 0) -> np.ndarray:
        """The patches of ``image`` moved by whole pixels (dx, dy): (n, size, size)."""
        span = np.arange(self.size)
        return image[
            (self.rows + dy)[:, None, None] + span[None, :, None],
            (self.cols + dx)[:, None, None] + span[None, None, :],
        ]

    def subset(self, keep: np.ndarray) -> Patches:
        """The patches where ``keep`` is True."""
        return Patches(self.rows[keep], self.cols[keep], self.size)


def margin(sigma: float) -> int:
    """Pixels around a tile that its smoothed and moved version needs."""
    return int(np.ceil(_REACH * sigma)) + 2


def _kernel(shift: float, sigma: float, derivative: bool = False) -> np.ndarray:
    """Taps ``h[j]`` such that ``sum_j h[j] x[i + j]`` is ``x`` smoothed, at ``i - shift``.

    A Gaussian of ``sigma`` >= 1.5 px sampled about the shift: its spectrum is
    below 2e-5 at the Nyquist frequency, so sampling it moves the smoothed image
    exactly (an interpolating kernel without smoothing leaves errors of ~0.2 % of
    a star's peak, enough to bias the shift by several thousandths of a pixel).
    With ``derivative``, the taps give the slope of the smoothed image instead.
    """
    half = margin(sigma) - 2
    u = np.arange(-half, half + 1) + shift
    taps = np.exp(-0.5 * (u / sigma) ** 2)
    total = taps.sum()
    if derivative:
        # d/di of sum_j G(j + shift) x[i + j] = -sum_j G'(u) x[i + j], G'(u) = -u G / s^2
        return (u / sigma**2) * taps / total
    return taps / total


def noise_gains(sigma: float) -> tuple[float, float]:
    """Variance of white noise of unit variance after smoothing, and in each slope."""
    smooth = float(np.sum(_kernel(0.0, sigma) ** 2))
    slope = float(np.sum(_kernel(0.0, sigma, derivative=True) ** 2))
    return smooth * smooth, slope * smooth


def moved(patches: np.ndarray, shift_x: float, shift_y: float, sigma: float) -> np.ndarray:
    """Patches smoothed and moved by (shift_x, shift_y), less their margins."""
    edge = margin(sigma)
    inner = slice(edge, patches.shape[1] - edge)
    out = correlate1d(patches, _kernel(shift_x, sigma), axis=2, mode="nearest")[:, :, inner]
    out = correlate1d(out, _kernel(shift_y, sigma), axis=1, mode="nearest")
    return out[:, inner, :]


def _kernels(shifts: np.ndarray, sigma: float) -> np.ndarray:
    """`_kernel` for each of ``shifts``: (n, taps)."""
    half = margin(sigma) - 2
    u = np.arange(-half, half + 1)[None, :] + shifts[:, None]
    taps = np.exp(-0.5 * (u / sigma) ** 2)
    return taps / taps.sum(axis=1, keepdims=True)


def moved_each(patches: np.ndarray, shift_x: np.ndarray, shift_y: np.ndarray, sigma: float):
    """As `moved`, each patch by its own (shift_x, shift_y)."""
    edge = margin(sigma)
    n, size, _ = patches.shape
    inner = size - 2 * edge
    taps_x, taps_y = _kernels(shift_x, sigma), _kernels(shift_y, sigma)
    offset = edge - (taps_x.shape[1] // 2)
    along = np.zeros((n, size, inner))
    for k in range(taps_x.shape[1]):
        start = offset + k
        along += taps_x[:, k, None, None] * patches[:, :, start : start + inner]
    out = np.zeros((n, inner, inner))
    for k in range(taps_y.shape[1]):
        start = offset + k
        out += taps_y[:, k, None, None] * along[:, start : start + inner, :]
    return out


def smoothed_gradient(patches: np.ndarray, sigma: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact x and y slopes of the smoothed patches, less their margins."""
    edge = margin(sigma)
    inner = slice(edge, patches.shape[1] - edge)
    smooth, slope = _kernel(0.0, sigma), _kernel(0.0, sigma, derivative=True)
    along_x = correlate1d(patches, slope, axis=2, mode="nearest")[:, :, inner]
    gx = correlate1d(along_x, smooth, axis=1, mode="nearest")[:, inner, :]
    along_y = correlate1d(patches, smooth, axis=2, mode="nearest")[:, :, inner]
    gy = correlate1d(along_y, slope, axis=1, mode="nearest")[:, inner, :]
    return gx, gy


def find_tiles(clean: np.ndarray, noise: float, tile: int) -> tuple[np.ndarray, np.ndarray]:
    """Rows and columns (in tiles) of the tiles whose binned energy beats the noise."""
    rows, cols = clean.shape[0] // tile, clean.shape[1] // tile
    per = tile // _BIN
    binned = clean[: rows * tile, : cols * tile].reshape(rows * per, _BIN, cols * per, _BIN)
    binned = binned.sum(axis=(1, 3))
    squares = (binned**2).reshape(rows, per, cols, per).sum(axis=(1, 3))
    bin_variance = _BIN * _BIN * noise**2
    count = per * per
    energy = (squares - count * bin_variance) / (np.sqrt(2.0 * count) * bin_variance)
    # a noise-free frame has no noise to stand above: its faintest tiles hold nothing
    floor = _DYNAMIC_RANGE * squares.max()
    return np.nonzero((energy > _FOUND_SIGMAS) & (squares > floor))


def rms_width(patches: np.ndarray, noise: float) -> float:
    """RMS width of the stars, sqrt(sum I^2 / sum |grad I|^2), noise taken out (0: none)."""
    gy = 0.5 * (patches[:, 2:, 1:-1] - patches[:, :-2, 1:-1])
    gx = 0.5 * (patches[:, 1:-1, 2:] - patches[:, 1:-1, :-2])
    inner = patches[:, 1:-1, 1:-1]
    n = inner.size
    signal = float(np.sum(inner**2)) - n * noise**2
    slope = float(np.sum(gx**2 + gy**2)) - n * noise**2  # each slope: noise^2 / 2
    if signal <= 0 or slope <= 0:
        return 0.0
    return float(np.sqrt(signal / slope))


def saturation(projections: Projections) -> float:
    """Level above the sky (clean units) from which pixels may be saturated (inf: none).

    A frame is taken to saturate when several pixels share its highest value far
    above the sky, as clipped pixels do; from 90 % of that level up, a detector is
    not trusted to be linear.
    """
    pixels, sky = projections.pixels, projections.sky
    top = pixels.max()
    if not float(top) - sky.level > _SATURATED_SIGMAS * sky.noise:
        return float("inf")
    if np.count_nonzero(pixels == top) < _PLATEAU:
        return float("inf")
    return _LINEAR * (float(top) - sky.level)


def bad_pixels(projections: Projections) -> np.ndarray | None:
    """Pixels not to use, and those near them: defects, masked, NaN (None: none)."""
    rows, cols, _ = projections.corrections
    if rows.size == 0 and projections.invalid.size == 0:
        return None
    bad = np.zeros(projections.pixels.shape, dtype=bool)
    bad[rows, cols] = True
    bad.ravel()[projections.invalid] = True
    return binary_dilation(bad, iterations=_BAD_REACH)


def clean_block(projections: Projections, rows: slice, cols: slice) -> np.ndarray:
    """Pixels of a block less the sky surface and the fixed pattern, defects repaired."""
    block = projections.pixels[rows, cols].astype(np.float64)
    row_index, col_index = np.arange(rows.start, rows.stop), np.arange(cols.start, cols.stop)
    block -= projections.sky.at(row_index[:, None], col_index[None, :])
    block -= projections.level_x[cols][None, :] + projections.level_y[rows][:, None]
    defect_rows, defect_cols, excess = projections.corrections
    inside = (defect_rows >= rows.start) & (defect_rows < rows.stop)
    inside &= (defect_cols >= cols.start) & (defect_cols < cols.stop)
    if inside.any():
        at = (defect_rows[inside] - rows.start, defect_cols[inside] - cols.start)
        np.subtract.at(block, at, excess[inside])
    return block


def clean_patches(projections: Projections, patches: Patches, dy=0, dx=0) -> np.ndarray:
    """The patches of the frame's pixels moved by whole pixels (dx, dy), cleaned.

    ``dx`` and ``dy`` are one offset for all patches or one for each.
    """
    rows, cols = patches.rows + dy, patches.cols + dx
    row0, col0 = int(rows.min()), int(cols.min())
    row1, col1 = int(rows.max()) + patches.size, int(cols.max()) + patches.size
    block = clean_block(projections, slice(row0, row1), slice(col0, col1))
    return Patches(rows - row0, cols - col0, patches.size).of(block)
