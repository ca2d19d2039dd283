"""Sky, gradients and fixed patterns along one axis, from strip sums.

The fitted sky surface (`donutguide.measure.clean.sky`) is taken out first. What is
left in column ``x`` is the lower quartile, over horizontal strips, of the
strip's mean in that column. Stars occupy few strips of a column, so the quartile
sees the sky, its gradients and whatever runs the whole length of the column: a hot or
dead column, bias banding. It splits into a smooth part (sky and gradients,
always removed) and sharp features well above its noise (fixed pattern, removed
where significant, so that the noise of the estimate is not added elsewhere).
Where the pattern is everywhere (banding), all of it is removed. In a crowded field
every strip holds stars and the quartile holds their light: what the odd and the
even strips do not both see is the stars', and the pixels' fit, which would be
pulled by it, takes out only the shared part.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import pairwise

import numpy as np

from donutguide.measure.statistics import median, robust_spread, row_medians

__all__ = [
    "MIN_STRIPS",
    "Found",
    "axis_background",
    "axis_levels",
    "shared_background",
    "smooth_profile",
]

MIN_STRIPS = 5
_QUANTILE = 0.25
# standard deviation of the lower quartile of n normal samples is ~1.36 / sqrt(n) sigmas
_QUARTILE_SPREAD = 1.36
_FEATURE_SIGMAS = 4.0
_PATTERNED = 1.2
_SHARED = 0.5  # share of the correlation banding would give two halves of the strips, at least


def _low_quantile(values: np.ndarray) -> np.ndarray:
    """The lower quartile along axis 0 (sorting a short axis beats ``np.quantile``).

    A quartile rather than the median: in a crowded field a column can hold
    stars in many strips, and the median would take part of them for sky.
    """
    position = (values.shape[0] - 1) * _QUANTILE
    low = int(np.floor(position))
    high = min(low + 1, values.shape[0] - 1)
    # each column is sorted in place in a column-major copy: numpy sorts
    # contiguous columns about twice as fast as strided ones
    ordered = np.array(values, order="F")
    ordered.sort(axis=0)
    part = position - low
    return (1.0 - part) * ordered[low] + part * ordered[high]


def smooth_profile(level: np.ndarray, block: int) -> np.ndarray:
    """Return a smooth version of ``level`` that ignores narrow spikes.

    Medians of consecutive blocks of ``block`` samples, linearly interpolated
    between block centres (and held flat beyond the outer ones).
    """
    n = level.size
    n_blocks = max(1, n // block)
    edges = np.linspace(0, n, n_blocks + 1).astype(int)
    centres = 0.5 * (edges[:-1] + edges[1:]) - 0.5
    if np.all(np.diff(edges) == block):
        medians = row_medians(level[: n_blocks * block].reshape(n_blocks, block))
    else:
        medians = np.array([median(level[a:b]) for a, b in pairwise(edges)])
    return np.interp(np.arange(n), centres, medians)


@dataclass(frozen=True)
class Found:
    """What `axis_levels` found on its way to one axis's background: the part that both
    halves of the strips see (`shared_background`) is made from it."""

    strips: np.ndarray  # the strips as given
    strip_length: int
    level: np.ndarray  # their lower quartile, per pixel
    smooth: np.ndarray  # its smooth part
    spread: float  # the quartile's noise
    typical: float  # the robust spread of what is left over the smooth part
    significant: np.ndarray  # where that stands out of the noise


def axis_levels(
    strips: np.ndarray, strip_length: int, noise: float, fixed_pattern: bool
) -> tuple[np.ndarray, Found | None]:
    """`axis_background` (all of the pattern), and, where the part that both halves of
    the strips see may differ from it (a sharp feature or banding was taken out), what
    it was found from (`shared_background` makes that part); None where it is the same."""
    found = _found(strips, strip_length, noise, fixed_pattern)
    if found is None or not fixed_pattern:
        return (np.zeros(strips.shape[1]) if found is None else found.smooth), None
    patterned = found.typical > _PATTERNED * found.spread
    if patterned:  # banding everywhere: take all of it
        return found.level, found
    residual = found.level - found.smooth
    background = found.smooth + np.where(found.significant, residual, 0.0)
    return background, (found if found.significant.any() else None)


def axis_background(
    strips: np.ndarray, strip_length: int, noise: float, fixed_pattern: bool, shared: bool = False
) -> np.ndarray:
    """Return the sky left over, and the fixed pattern, of one pixel along a projection.

    Parameters
    ----------
    strips : ndarray, shape (n_strips, n)
        Sums of ``strip_length`` pixels along the projected axis, per strip,
        less the fitted sky surface.
    strip_length : int
        Pixels summed in each strip.
    noise : float
        Noise of one pixel: a feature counts as fixed pattern when it stands
        out of the noise of the quartile estimate, however common it is.
    fixed_pattern : bool
        Whether to remove sharp patterns as well as the smooth sky.
    shared : bool
        Whether to keep only the pattern that the odd and the even strips both
        see (see `_shared`): what is certainly the detector's, not the stars'.
    """
    background, found = axis_levels(strips, strip_length, noise, fixed_pattern)
    return background if not shared or found is None else shared_background(found)


def shared_background(found: Found) -> np.ndarray:
    """`axis_background` with ``shared``, from what `axis_levels` found (``found``)."""
    length = found.strip_length
    halves = _halves(found.strips, found.smooth * length) / length
    residual = found.level - found.smooth
    spread, typical = found.spread, found.typical
    if typical > _PATTERNED * spread and _shared(*halves, typical, spread):
        return found.level  # banding everywhere, both halves see it: take all of it
    # features seen alike by both halves (within 2 sigmas of the sky's noise, each
    # half's quartile twice as noisy, and a tenth of the feature for its own):
    # a column's defect, not its stars
    significant = found.significant & (
        np.abs(halves[0] - halves[1]) < 4.0 * spread + np.abs(residual) / 10
    )
    return found.smooth + np.where(significant, residual, 0.0)


def _found(
    strips: np.ndarray, strip_length: int, noise: float, fixed_pattern: bool
) -> Found | None:
    """The quartile of ``strips`` and what is found from it (None: too few strips)."""
    if strips.shape[0] < MIN_STRIPS:
        return None
    n = strips.shape[1]
    level = _low_quantile(strips) / strip_length
    smooth = smooth_profile(level, max(8, n // 32))
    if not fixed_pattern:
        return Found(strips, strip_length, level, smooth, 0.0, 0.0, np.zeros(n, dtype=bool))
    residual = level - smooth
    spread = _QUARTILE_SPREAD * noise / np.sqrt(strip_length * strips.shape[0])
    typical = robust_spread(residual)
    significant = np.abs(residual) > _FEATURE_SIGMAS * spread
    return Found(strips, strip_length, level, smooth, spread, typical, significant)


def _halves(strips: np.ndarray, smooth: np.ndarray) -> np.ndarray:
    """What is left over ``smooth`` in the lower quartiles of the odd and the even strips:
    (2, n); the whole's twice when there are too few strips to split."""
    if strips.shape[0] < 2 * MIN_STRIPS:
        return np.stack([_low_quantile(strips) - smooth] * 2)
    return np.stack([_low_quantile(strips[k::2]) - smooth for k in (0, 1)])


def _shared(a: np.ndarray, b: np.ndarray, typical: float, spread: float) -> bool:
    """Whether two halves of the strips see the same pattern.

    Banding runs the whole length of a row or column: the odd strips and the even
    ones see the same pattern, their correlation that of a pattern of rms
    ``sqrt(typical^2 - spread^2)`` in each half's noise (``sqrt(2)`` times the
    whole's ``spread``); at least `_SHARED` of it is asked. In a crowded field every
    strip holds some stars and the quartile is their light, which differs from strip
    to strip (~0 correlation) and moves with the stars.
    """
    pattern = typical**2 - spread**2
    expected = pattern / (pattern + 2.0 * spread**2)
    a, b = a - a.mean(), b - b.mean()
    scale = float(np.sqrt(np.sum(a * a) * np.sum(b * b)))
    return scale > 0 and float(np.sum(a * b)) / scale > _SHARED * expected
