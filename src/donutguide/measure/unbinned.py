"""The binned 2-D match refined on the unbinned pixels, with an uncertainty from the tiles.

The binned match (`coarse`) finds faint stars' motion to about a bin. Here both
frames, their broad structure already taken out, are smoothed by a Gaussian of
about a faint star's size (`_SMOOTHING`: the filter matched to it, which keeps its
light and averages the noise away), cropped to the sky they share at the binned
answer, and correlated within a bin of it; the highest peak, refined by a parabola,
is the start of Gauss–Newton (Lucas–Kanade) steps on the smoothed pixels.

The uncertainty is not taken from a noise model: the frames' fixed pattern,
banding and unresolved glow make their noise neither white nor known. Each 32 px
tile's contribution to the last step is a sample of what the noise does to it; the
scatter of those contributions (a cluster-robust sandwich) is the step's variance.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import fft
from scipy.ndimage import gaussian_filter, shift

from donutguide.measure.subpixel import parabola_peak

__all__ = ["refine_unbinned"]

_SMOOTHING = 2.0  # px: Gaussian sigma both frames are smoothed by
_TILE = 32  # px: the blocks whose scatter gives the uncertainty
_STEPS = 3  # Gauss-Newton steps from the correlation peak
_EDGE = 8  # px: left out at the cropped frames' edges, where the shifted reference is not known


def _common(reference, frame, dx: int, dy: int):
    """The reference and the frame cropped to the sky they share at a whole-pixel motion."""
    height, width = reference.shape
    ours = reference[max(0, -dy) : height + min(0, -dy), max(0, -dx) : width + min(0, -dx)]
    theirs = frame[max(0, dy) : height + min(0, dy), max(0, dx) : width + min(0, dx)]
    return ours, theirs


def _nearest_peak(ours: np.ndarray, theirs: np.ndarray, reach: int) -> tuple[float, float]:
    """The correlation peak (x, y) within ``reach`` px of no motion, to sub-pixel."""
    shape = tuple(fft.next_fast_len(side + 2 * reach) for side in ours.shape)
    correlation = fft.irfft2(fft.rfft2(theirs, shape) * np.conj(fft.rfft2(ours, shape)), shape)
    lags = np.arange(-reach, reach + 1)
    window = correlation[np.ix_(lags % shape[0], lags % shape[1])]
    row, col = np.unravel_index(int(np.argmax(window)), window.shape)
    y, x = float(lags[row]), float(lags[col])
    if 0 < row < window.shape[0] - 1:
        y += parabola_peak(*window[row - 1 : row + 2, col])
    if 0 < col < window.shape[1] - 1:
        x += parabola_peak(*window[row, col - 1 : col + 2])
    return x, y


def _tile_sums(values: np.ndarray) -> np.ndarray:
    """``values`` (..., h, w) summed over `_TILE` x `_TILE` tiles (the ragged edge dropped)."""
    height, width = (side // _TILE * _TILE for side in values.shape[-2:])
    blocks = values[..., :height, :width]
    blocks = blocks.reshape(*values.shape[:-2], height // _TILE, _TILE, width // _TILE, _TILE)
    return blocks.sum(axis=(-3, -1)).reshape(*values.shape[:-2], -1)


def _step(ours: np.ndarray, theirs: np.ndarray, motion: np.ndarray):
    """One Gauss–Newton step of the motion, and the step's covariance from the tiles' scatter."""
    moved = shift(ours, motion[::-1], order=3, mode="nearest")
    inner = (slice(_EDGE, -_EDGE), slice(_EDGE, -_EDGE))
    model, data = moved[inner], theirs[inner]
    slopes = np.stack([np.gradient(moved, axis=1)[inner], np.gradient(moved, axis=0)[inner]])
    amplitude = float(np.vdot(model, data) / max(np.vdot(model, model), 1e-300))
    residual = data - amplitude * model
    scores = _tile_sums(slopes * residual)  # (2, tiles)
    normal = amplitude * np.einsum("ihw,jhw->ij", slopes, slopes)
    if not (amplitude > 0 and np.linalg.det(normal) > 0):
        return None
    inverse = np.linalg.inv(normal)
    # the frame is the reference moved: its residual is -amplitude * slopes . step
    step = -(inverse @ scores.sum(axis=1))
    centred = scores - scores.mean(axis=1, keepdims=True)
    tiles = scores.shape[1]
    meat = centred @ centred.T * tiles / max(tiles - 2, 1)
    return step, inverse @ meat @ inverse.T


def refine_unbinned(
    reference: np.ndarray, frame: np.ndarray, start: tuple[float, float], reach: int
) -> tuple[float, float, float, float] | None:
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
    (x, y, sigma_x, sigma_y) or None
        None when the shared sky is too small or the steps fail.
    """
    dx, dy = round(start[0]), round(start[1])
    ours, theirs = _common(reference, frame, dx, dy)
    if min(ours.shape) < 2 * _EDGE + 2 * _TILE:
        return None
    ours, theirs = gaussian_filter(ours, _SMOOTHING), gaussian_filter(theirs, _SMOOTHING)
    motion = np.array(_nearest_peak(ours, theirs, reach))
    covariance = None
    for _ in range(_STEPS):
        stepped = _step(ours, theirs, motion)
        if stepped is None:
            return None
        step, covariance = stepped
        motion = motion + step
        if not np.all(np.abs(motion) <= reach + 1.0):
            return None
    sigma_x, sigma_y = (math.sqrt(max(float(v), 0.0)) for v in np.diag(covariance))
    return dx + float(motion[0]), dy + float(motion[1]), sigma_x, sigma_y
