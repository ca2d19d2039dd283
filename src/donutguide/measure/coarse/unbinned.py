"""The binned 2-D match refined on the unbinned pixels, with an uncertainty from the tiles.

The binned match (`binned`) finds a faint field's motion to about a bin. Here the
reference is cut into `_TILE` px tiles and each is correlated with the frame at
the lags within a bin of that answer (one stacked FFT), so the correlation is a
sum of the tiles' own. The detector's zero-lag spike (`detector_spike`) is taken
out of each tile's correlation; the correlation is then smoothed by a Gaussian of
`_SMOOTHING` px (the same as smoothing both frames by ``_SMOOTHING / sqrt(2)``:
the filter matched to a faint star, which keeps its light and averages the noise
away). One Newton step on the smoothed peak's top gives the sub-pixel motion, and
the peak's height over the reference's own smoothed correlation at zero lag (its
white part, noise and fixed pattern, taken out the same way) the frame's starlight
over the reference's.

The uncertainty does not come from a noise model: a frame's fixed pattern,
banding and unresolved glow make its noise neither white nor known. Each tile's
share of that Newton step is a sample of what the noise does to it; their
scatter (a cluster-robust sandwich) is the step's variance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import fft
from scipy.ndimage import gaussian_filter

from donutguide.measure.clean.detector import spike
from donutguide.measure.refine.tiles import gaussian_taps
from donutguide.measure.statistics import sandwich

__all__ = ["Refined", "refine_unbinned"]

_TILE = 32  # px: each tile of the reference is correlated on its own
_SMOOTHING = 2.8  # px: Gaussian sigma the correlation is smoothed by (2 px on each frame)
_REACH = 4  # the smoothing reaches this many sigmas
_WHITE_DOUBT = 0.25  # the reference's starlight must be this much of its white part, at least


@dataclass(frozen=True)
class Refined:
    """The refined motion (x, y), its one-sigma uncertainty, and the frame's starlight
    over the reference's (``flux_ratio``, NaN when the reference shows none)."""

    x: float
    y: float
    sigma_x: float
    sigma_y: float
    flux_ratio: float


def _tiles(reference: np.ndarray, frame: np.ndarray, lag: tuple[int, int], half: int):
    """The reference's tiles (n, T, T) and the frame around each at ``lag`` ± ``half``.

    Only tiles whose frame window lies wholly in the frame are kept; also returned,
    their top-left rows and columns.
    """
    height, width = reference.shape
    dx, dy = lag
    rows = np.arange(0, height - _TILE + 1, _TILE)
    cols = np.arange(0, width - _TILE + 1, _TILE)
    rows = rows[(rows + dy - half >= 0) & (rows + dy + half + _TILE <= height)]
    cols = cols[(cols + dx - half >= 0) & (cols + dx + half + _TILE <= width)]
    top, left = (grid.ravel() for grid in np.meshgrid(rows, cols, indexing="ij"))
    span = np.arange(_TILE)
    ours = reference[(top[:, None] + span)[:, :, None], (left[:, None] + span)[:, None, :]]
    wide = np.arange(_TILE + 2 * half)
    start_row, start_col = top + dy - half, left + dx - half
    theirs = frame[(start_row[:, None] + wide)[:, :, None], (start_col[:, None] + wide)[:, None, :]]
    return ours, theirs, top, left


def _tile_correlations(ours: np.ndarray, theirs: np.ndarray, half: int) -> np.ndarray:
    """Each tile's correlation at lags -half..half about the window's centre: (n, L, L)."""
    size = fft.next_fast_len(theirs.shape[1])
    shape = (size, size)
    spectra = fft.rfft2(theirs, shape) * np.conj(fft.rfft2(ours, shape))
    return fft.irfft2(spectra, shape)[:, : 2 * half + 1, : 2 * half + 1]


def _spikes(reference, frame, top, left) -> np.ndarray:
    """The detector's spike in each tile's zero-lag correlation of ``reference`` and ``frame``."""
    span = np.arange(_TILE)
    rows, cols = (top[:, None] + span)[:, :, None], (left[:, None] + span)[:, None, :]
    ours = reference[rows, cols]
    height, width = frame.shape

    def correlation(dy: int, dx: int) -> np.ndarray:
        theirs = frame[(rows + dy).clip(0, height - 1), (cols + dx).clip(0, width - 1)]
        return np.einsum("nij,nij->n", ours, theirs)

    return spike(correlation, ours, frame[rows, cols])


def refine_unbinned(
    reference: np.ndarray, frame: np.ndarray, start: tuple[float, float], reach: int
) -> Refined | None:
    """The motion (x, y) of ``frame`` near ``start`` and its uncertainty (sigma_x, sigma_y).

    Parameters
    ----------
    reference, frame : ndarray, shape (height, width)
        Pixels less their sky, fixed pattern and broad structure.
    start : (float, float)
        The binned match's motion, in pixels.
    reach : int
        How far from ``start`` the correlation peak is looked for (about a bin).

    Returns
    -------
    Refined or None
        None when too few tiles share sky, or the smoothed peak has no clear top
        within ``reach``.
    """
    lag = (round(start[0]), round(start[1]))
    half = reach + math.ceil(_REACH * _SMOOTHING)
    ours, theirs, top, left = _tiles(reference, frame, lag, half)
    if top.size < 3:
        return None
    correlations = _tile_correlations(ours, theirs, half)
    at = (-lag[1] + half, -lag[0] + half)  # where zero lag sits in the tiles' windows
    if all(0 <= index <= 2 * half for index in at):
        correlations[:, at[0], at[1]] -= _spikes(reference, frame, top, left)
    taps = _taps(2 * half + 1)
    total = taps @ correlations.sum(axis=0) @ taps.T  # smoothed
    inner = slice(half - reach, half + reach + 1)
    row, col = np.unravel_index(int(np.argmax(total[inner, inner])), total[inner, inner].shape)
    if not (0 < row < 2 * reach and 0 < col < 2 * reach):
        return None
    row, col = row + half - reach, col + half - reach
    # each tile's smoothed correlation at the 3 x 3 lags around the peak
    patches = np.einsum(
        "nij,ai,bj->nab", correlations, taps[row - 1 : row + 2], taps[col - 1 : col + 2]
    )
    stepped = _newton(patches)
    if stepped is None:
        return None
    step, covariance = stepped
    x = lag[0] + col - half + float(step[0])
    y = lag[1] + row - half + float(step[1])
    own = _own_peak(reference, top, left)
    flux_ratio = float(total[row, col]) / own
    return Refined(x, y, math.sqrt(covariance[0, 0]), math.sqrt(covariance[1, 1]), flux_ratio)


def _taps(length: int) -> np.ndarray:
    """The smoothing as a matrix (length, length): row ``i`` holds the Gaussian about ``i``.

    Sampled, cut at `_REACH` sigmas and normalised to a sum of 1 (as
    ``scipy.ndimage.gaussian_filter`` does, with zeros beyond the ends).
    """
    offsets = np.arange(length)[None, :] - np.arange(length)[:, None]
    radius = int(_REACH * _SMOOTHING + 0.5)
    kernel = gaussian_taps(np.arange(-radius, radius + 1), _SMOOTHING)
    near = np.abs(offsets) <= radius
    weights = np.zeros((length, length))
    weights[near] = kernel[offsets[near] + radius]
    return weights


def _newton(patches: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """One Newton step to the top of the tiles' summed 3 x 3 ``patches``, and its covariance.

    None when the sum has no top there (not concave) or the step leaves the patch.
    """
    gradients, hessians = _derivatives(patches)
    hessian = hessians.sum(axis=0)
    if not (hessian[0, 0] < 0 and np.linalg.det(hessian) > 0):
        return None
    inverse = np.linalg.inv(hessian)
    step = -(inverse @ gradients.sum(axis=0))
    if not np.all(np.abs(step) <= 1.0):
        return None
    scores = gradients + hessians @ step  # each tile's score where the peak is (they sum to 0)
    return step, sandwich(inverse, scores, 2)


def _own_peak(reference: np.ndarray, top: np.ndarray, left: np.ndarray) -> float:
    """The tiles' smoothed correlation with the reference itself at zero lag, less its white part.

    The same sum as the frame's correlation, over the same tiles: each pixel times
    the reference smoothed as the correlation is, less the smoothing kernel's
    weight at zero lag times the white spike (noise and fixed pattern) there. NaN
    when what is left is less than `_WHITE_DOUBT` of the white part taken out: noise
    correlated between neighbouring pixels (readout can make it) moves that estimate
    by a few per cent, and a faint field's starlight is then lost in it.
    """
    blurred = gaussian_filter(reference, _SMOOTHING, mode="constant", truncate=_REACH)
    span = np.arange(_TILE)
    rows, cols = (top[:, None] + span)[:, :, None], (left[:, None] + span)[:, None, :]
    total = float(np.einsum("nij,nij->", reference[rows, cols], blurred[rows, cols]))
    middle = _taps(1)[0, 0]  # the kernel's weight at its middle, on each axis
    weight = float(middle * middle)
    white = weight * float(_spikes(reference, reference, top, left).sum())
    own = total - white
    return own if own > _WHITE_DOUBT * white else math.nan


def _derivatives(patch: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each tile's gradient (n, 2) and Hessian (n, 2, 2) at the middle of its 3 x 3 patch (x, y)."""
    gx = 0.5 * (patch[:, 1, 2] - patch[:, 1, 0])
    gy = 0.5 * (patch[:, 2, 1] - patch[:, 0, 1])
    hxx = patch[:, 1, 2] - 2 * patch[:, 1, 1] + patch[:, 1, 0]
    hyy = patch[:, 2, 1] - 2 * patch[:, 1, 1] + patch[:, 0, 1]
    hxy = 0.25 * (patch[:, 2, 2] - patch[:, 2, 0] - patch[:, 0, 2] + patch[:, 0, 0])
    gradients = np.stack([gx, gy], axis=1)
    hessians = np.stack([np.stack([hxx, hxy], axis=1), np.stack([hxy, hyy], axis=1)], axis=1)
    return gradients, hessians
