"""Tiles of a frame that carry starlight, smoothed, and moved by a sub-pixel shift.

The 2-D refinement (`donutguide.measure.refine.pixels`) touches only these: the empty
sky between the stars holds no information on the shift. A tile is kept when the
energy of its 4x4 binned pixels stands clearly above what the noise gives, which
finds faint broad donuts as surely as bright compact stars.
"""

from __future__ import annotations

import numpy as np
from numpy.polynomial.hermite_e import hermeval
from scipy.ndimage import correlate1d

from donutguide.measure.arrays import nonzero

__all__ = [
    "TILE",
    "find_tiles",
    "gaussian_taps",
    "margin",
    "moved",
    "moved_each",
    "noise_gains",
    "rms_width",
    "smoothed_gradient",
    "smoothed_laplacian",
]

TILE = 32  # px: tile side
_BIN = 4  # px: tiles are found from 4x4 binned sums
_FOUND_SIGMAS = 5.0  # a tile is kept when its binned energy stands this far above noise
_DYNAMIC_RANGE = 1e-8  # a tile with less than this of the brightest tile's energy is empty
_REACH = 4.0  # the smoothing kernel reaches this many sigmas


def margin(sigma: float) -> int:
    """Pixels around a tile that its smoothed and moved version needs."""
    return int(np.ceil(_REACH * sigma)) + 2


def _kernel(shift: float, sigma: float, derivative: int = 0) -> np.ndarray:
    """Taps ``h[j]`` such that ``sum_j h[j] x[i + j]`` is ``x`` smoothed, at ``i - shift``.

    A Gaussian of ``sigma`` >= 1.5 px sampled about the shift: its spectrum is
    below 2e-5 at the Nyquist frequency, so sampling it moves the smoothed image
    exactly (an interpolating kernel without smoothing leaves errors of ~0.2 % of
    a star's peak, enough to bias the shift by several thousandths of a pixel).
    With ``derivative`` n, the taps give the n-th derivative of the smoothed image
    instead: ``(-1)^n G^(n)(u)``, that is ``He_n(u / s) G / s^n`` (Hermite polynomials).
    """
    half = margin(sigma) - 2
    u = np.arange(-half, half + 1) + shift
    taps = gaussian_taps(u, sigma)
    if derivative:
        taps *= hermeval(u / sigma, [0.0] * derivative + [1.0]) / sigma**derivative
    return taps


def noise_gains(sigma: float) -> tuple[float, float, float, float]:
    """What white noise of unit variance becomes in the smoothed patches and their slopes.

    Returns the variance of a smoothed pixel, of each slope, of the Laplacian, and the
    covariance of a smoothed pixel with the Laplacian at it (the slopes are
    uncorrelated with both).
    """
    g, slope, curve = (_kernel(0.0, sigma, derivative=k) for k in (0, 1, 2))
    smooth, cross = float(g @ g), float(g @ curve)
    laplacian = 2.0 * float(curve @ curve) * smooth + 2.0 * cross**2
    return smooth * smooth, float(slope @ slope) * smooth, laplacian, 2.0 * cross * smooth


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
    return gaussian_taps(np.arange(-half, half + 1)[None, :] + shifts[:, None], sigma)


def gaussian_taps(offsets: np.ndarray, sigma: float) -> np.ndarray:
    """A Gaussian of ``sigma`` sampled at ``offsets`` (px), each row summing to 1."""
    taps = np.exp(-0.5 * (offsets / sigma) ** 2)
    return taps / taps.sum(axis=-1, keepdims=True)


def _first_tap(size: int, inner: int, count: int) -> int:
    """Where the first of ``count`` taps falls for the first pixel kept of a line of
    ``size`` (its margins less, ``inner`` are kept): the taps centred in the margin."""
    return (size - inner) // 2 - count // 2


def _banded(taps: np.ndarray, size: int, inner: int) -> np.ndarray:
    """The matrices (n, inner, size) whose products with lines apply ``taps`` (n, count).

    Row ``i`` of matrix ``k`` holds the taps ``taps[k]`` from column ``i + offset`` on, the
    offset centring them in the margin: ``matrix @ line`` is the line moved and smoothed,
    less its margins.
    """
    n, count = taps.shape
    offset = _first_tap(size, inner, count)
    out = np.zeros((n, inner, size))
    at = offset + np.arange(inner)[:, None] + np.arange(count)[None, :]  # (inner, taps)
    out[:, np.arange(inner)[:, None], at] = taps[:, None, :]
    return out


def moved_each(patches: np.ndarray, shift_x: np.ndarray, shift_y: np.ndarray, sigma: float):
    """As `moved`, each patch by its own (shift_x, shift_y).

    Each patch is moved by two products with a banded matrix each, rows then columns:
    one matrix for all patches when they all move alike (a field that did not turn),
    one per patch otherwise. The products are made as a stack of small ones in one
    call: a large product is shared out among threads, which wait on each other
    where the processor is busy with other programs. The patches moved keep their
    dtype (float32 patches: float32 products).
    """
    n, size = patches.shape[:2]
    inner = size - 2 * margin(sigma)
    shift_x, shift_y = np.asarray(shift_x, dtype=float), np.asarray(shift_y, dtype=float)
    if n and np.all(shift_x == shift_x[0]) and np.all(shift_y == shift_y[0]):
        shift_x, shift_y = shift_x[:1], shift_y[:1]
    along_x = _banded(_kernels(shift_x, sigma), size, inner).astype(patches.dtype, copy=False)
    along_y = _banded(_kernels(shift_y, sigma), size, inner).astype(patches.dtype, copy=False)
    return along_y @ (patches @ np.swapaxes(along_x, 1, 2))


def smoothed_derivative(patches: np.ndarray, sigma: float, along_x: int, along_y: int):
    """Exact derivative of the smoothed patches, ``along_x`` times in x and ``along_y`` in y,
    less their margins."""
    edge = margin(sigma)
    inner = slice(edge, patches.shape[1] - edge)
    out = correlate1d(patches, _kernel(0.0, sigma, along_x), axis=2, mode="nearest")
    return correlate1d(out[:, :, inner], _kernel(0.0, sigma, along_y), axis=1, mode="nearest")[
        :, inner, :
    ]


def smoothed_gradient(patches: np.ndarray, sigma: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact x and y slopes of the smoothed patches, less their margins."""
    return smoothed_derivative(patches, sigma, 1, 0), smoothed_derivative(patches, sigma, 0, 1)


def smoothed_laplacian(patches: np.ndarray, sigma: float, slopes: bool = False):
    """Exact Laplacian of the smoothed patches, less their margins (or, with ``slopes``,
    its x and y slopes).

    What a slight blur does: a patch smoothed further by a Gaussian of variance
    ``2 b`` is, to first order in ``b``, the patch plus ``b`` times this.
    """
    if slopes:
        terms = (((3, 0), (1, 2)), ((2, 1), (0, 3)))  # d/dx and d/dy of d2/dx2 + d2/dy2
        return tuple(sum(smoothed_derivative(patches, sigma, *t) for t in pair) for pair in terms)
    return smoothed_derivative(patches, sigma, 2, 0) + smoothed_derivative(patches, sigma, 0, 2)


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
    return nonzero((energy > _FOUND_SIGMAS) & (squares > floor))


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
