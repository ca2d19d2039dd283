"""A coarse 2-D match, for frames whose projections find no trustworthy peak.

A faint field (a globular cluster at 5 s, one star at the limit of detection) or a
banded one holds too little starlight per row or column for its projections, yet
plenty in its pixels taken together. Both frames, cleaned of sky, fixed pattern and
defects, are binned to at most `_SIDE` px a side and cross-correlated in 2-D by FFT
(zero-padded: no wrap-around). Structure broader than `_BROAD` px (a cluster's
unresolved glow, what is left of the sky) is taken out first: it would make the
peak a wide hump with no clear top.

An uncalibrated detector's own pattern, the same at the same pixels in every
frame, correlates at zero lag alone: when the unbinned frames show that spike
(`clean.detector`), its height is taken out of the binned correlation at zero lag; the
stars' own peak, at zero lag or elsewhere, stays. A binned answer is then refined
on the unbinned pixels (`unbinned`).

The highest peak within the search is the whole-bin motion, refined by a parabola
on each axis; the engine refines it further on the projections of the common sky
and on the pixels. Its significance is the peak's height over the spread of the
correlation elsewhere, and its distinctness the peak's height over the next
highest peak away from it: another field gives many peaks of about the same height.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import fft
from scipy.ndimage import uniform_filter1d

from donutguide.measure.clean.detector import detector_spike
from donutguide.measure.coarse.subpixel import parabola_peak
from donutguide.measure.coarse.unbinned import refine_unbinned
from donutguide.measure.statistics import median, robust_spread

__all__ = ["CoarseMatch", "coarse_match"]

_SIDE = 256  # px: the binned frames are at most this long a side
_APART = 2  # bins: peaks closer than this to the highest are part of it
_FEWEST = 8  # bins: a binned frame shorter than this a side holds too little to match
_BROAD = 16.0  # px: structure broader than this (Gaussian sigma) is taken out before matching


@dataclass(frozen=True)
class CoarseMatch:
    """The 2-D match: star motion (x, y) in pixels, its significance and distinctness.

    ``sigma_x``, ``sigma_y``: its one-sigma uncertainty (NaN when not known: the
    engine refines it then). ``flux_ratio``: the frame's starlight over the
    reference's (NaN: not measured). ``pattern``: the frames share a detector
    pattern, which any other comparison of their pixels would take for stars.
    """

    x: float
    y: float
    significance: float
    distinct: float
    sigma_x: float = math.nan
    sigma_y: float = math.nan
    flux_ratio: float = math.nan
    pattern: bool = False


def _binned(image: np.ndarray, factor: int) -> np.ndarray:
    """``image`` summed over ``factor`` x ``factor`` blocks (the ragged edge dropped)."""
    height, width = (side // factor * factor for side in image.shape)
    blocks = image[:height, :width].reshape(height // factor, factor, width // factor, factor)
    binned = blocks.sum(axis=(1, 3))
    # banding that differs from frame to frame: take out what each row and column shares
    binned -= np.median(binned, axis=1, keepdims=True)
    binned -= np.median(binned, axis=0, keepdims=True)
    return _without_broad(binned, _broad(factor))


def _without_broad(image: np.ndarray, sigma: float) -> np.ndarray:
    """``image`` less its structure broader than ``sigma`` px.

    The broad structure is the image smoothed three times by a box of about
    ``2 sigma`` a side on each axis, close to a Gaussian of ``sigma`` and as cheap
    for any ``sigma``.
    """
    width = max(1, round(2.0 * sigma)) | 1  # odd: centred
    smooth = image
    for axis in (0, 1):
        for _ in range(3):
            smooth = uniform_filter1d(smooth, width, axis=axis, mode="nearest")
    return image - smooth


def _broad(factor: int) -> float:
    """Sigma, in bins, of the structure taken out of frames binned by ``factor``."""
    return _BROAD / factor


def _spike_gain(factor: int) -> float:
    """What a white pattern's zero-lag correlation becomes once binned and `_broad` removed.

    Binning sums it (its zero-lag correlation unchanged); taking out the broad
    structure, ``b - g * b`` with ``g`` the smoothing, scales it by the sum of the
    squared taps of ``delta - g``.
    """
    sigma = _broad(factor)
    half = math.ceil(4 * sigma)
    impulse = np.zeros((2 * half + 1, 2 * half + 1))
    impulse[half, half] = 1.0
    return float(np.sum(_without_broad(impulse, sigma) ** 2))


def coarse_match(
    reference: np.ndarray, frame: np.ndarray, reach: float, noise: tuple[float, float]
) -> CoarseMatch | None:
    """Match two cleaned frames in 2-D within ``reach`` px per axis (None: too small).

    Parameters
    ----------
    reference, frame : ndarray, shape (height, width)
        Pixels less their sky and fixed pattern.
    reach : float
        Largest motion searched for, per axis, in pixels.
    noise : (float, float)
        Noise of one pixel of the reference and of the frame.
    """
    factor = max(1, math.ceil(max(reference.shape) / _SIDE))
    if min(reference.shape) // factor < _FEWEST:
        return None
    ours, theirs = _binned(reference, factor), _binned(frame, factor)
    height, width = ours.shape
    shape = (fft.next_fast_len(2 * height), fft.next_fast_len(2 * width))
    most = int(min(reach / factor, height - 2, width - 2))
    lags = np.arange(-most, most + 1)
    spectrum = fft.rfft2(theirs, shape) * np.conj(fft.rfft2(ours, shape))
    correlation = fft.irfft2(spectrum, shape)
    spike = detector_spike(reference, frame)
    correlation[0, 0] -= spike * _spike_gain(factor)
    dx, dy, significance, distinct, peak = _peak(correlation, lags)
    found = {"significance": significance, "distinct": distinct, "pattern": spike > 0}
    if factor == 1:
        sigma_x, sigma_y = _sigmas(ours, peak, noise)
        return CoarseMatch(dx, dy, sigma_x=sigma_x, sigma_y=sigma_y, **found)
    broad = [_without_broad(image, _BROAD) for image in (reference, frame)]
    refined = refine_unbinned(*broad, (dx * factor, dy * factor), factor)
    if refined is None:
        return CoarseMatch(dx * factor, dy * factor, **found)
    return CoarseMatch(
        refined.x,
        refined.y,
        sigma_x=refined.sigma_x,
        sigma_y=refined.sigma_y,
        flux_ratio=refined.flux_ratio,
        **found,
    )


def _peak(correlation: np.ndarray, lags: np.ndarray) -> tuple[float, ...]:
    """The highest peak within ``lags``: x, y (in bins), significance, distinctness, height."""
    window = correlation[np.ix_(lags % correlation.shape[0], lags % correlation.shape[1])]
    row, col = np.unravel_index(int(np.argmax(window)), window.shape)
    peak = float(window[row, col])
    level = median(window.ravel())
    spread = robust_spread(window.ravel())
    away = window.copy()
    away[max(row - _APART, 0) : row + _APART + 1, max(col - _APART, 0) : col + _APART + 1] = -np.inf
    runner_up = float(away.max()) if np.isfinite(away.max()) else level
    dy, dx = float(lags[row]), float(lags[col])
    if 0 < row < window.shape[0] - 1:
        dy += parabola_peak(*window[row - 1 : row + 2, col])
    if 0 < col < window.shape[1] - 1:
        dx += parabola_peak(*window[row, col - 1 : col + 2])
    significance = (peak - level) / spread if spread > 0 else math.inf
    distinct = (peak - level) / max(runner_up - level, 1e-300)
    return dx, dy, float(significance), float(distinct), peak


def _sigmas(reference: np.ndarray, peak: float, noise: tuple[float, float]) -> tuple[float, float]:
    """Uncertainty (x, y) of the correlation peak's position, from the reference's slopes.

    For a frame ``a`` times the reference moved, plus noise, the peak's position
    scatters by sqrt(noise_f^2 + a^2 noise_r^2) / (a sqrt(sum of squared slopes));
    ``a`` is the peak's height over the reference's energy, the reference's noise
    taken out of its energy and of its slopes' first.
    """
    noise_reference, noise_frame = noise
    energy = float(np.sum(reference**2)) - reference.size * noise_reference**2
    amplitude = peak / energy if energy > 0 else math.nan
    spread = math.sqrt(noise_frame**2 + amplitude**2 * noise_reference**2)
    sigmas = []
    for axis in (1, 0):
        slopes = np.gradient(reference, axis=axis)
        information = float(np.sum(slopes**2)) - slopes.size * 0.5 * noise_reference**2
        good = information > 0 and amplitude > 0
        sigmas.append(spread / (amplitude * math.sqrt(information)) if good else math.nan)
    return sigmas[0], sigmas[1]
