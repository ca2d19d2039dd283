"""The detector's own pattern, recognised where two frames correlate at zero lag.

An uncalibrated detector adds a pattern of its own (warm and hot pixels, dark
structure), the same at the same pixels in every frame. Between two frames it
correlates at zero lag and there only: a spike one pixel wide on the
correlation. A star's correlation peak falls smoothly: even an under-sampled star
(FWHM 1.5 px) drops no more from one pixel away to zero lag than from two pixels
away to one. So where the step up to zero lag is several times the step before it,
the excess is the detector's, not the stars'; a real zero shift keeps its own
smooth peak.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

__all__ = ["SPIKE_LAGS", "detector_spike", "spike", "spike_excess"]

# (dy, dx): zero lag, the four lags one pixel away, the four two pixels away
SPIKE_LAGS = ((0, 0), (0, 1), (0, -1), (1, 0), (-1, 0), (0, 2), (0, -2), (2, 0), (-2, 0))
_SPIKE = 2.0  # a step up to zero lag this many times the one before it is the detector's
_SIGNIFICANT = 8.0  # and the spike this many times the noise of one lag's correlation


def spike_excess(lagged: np.ndarray, noise: float) -> np.ndarray:
    """The detector's share of the zero-lag correlation, from the correlations at `SPIKE_LAGS`.

    Parameters
    ----------
    lagged : ndarray, shape (9, n)
        The correlation of ``n`` parts of the frames (tiles, or the whole frame) at
        each of `SPIKE_LAGS`.
    noise : float
        The noise of the parts' summed correlation at one lag: the square root of
        the sum of ``reference**2 * frame**2`` over their pixels (for frames whose
        noise is independent). The spike must stand `_SIGNIFICANT` times above it:
        between independent frames with nothing in common, the steps are noise.

    Returns
    -------
    ndarray, shape (n,)
        Each part's excess at zero lag over the straight line through its
        correlations two and one pixels away (a smooth peak's top lies above that
        line: the estimate leans low); all zero unless the parts together show a
        spike.
    """
    lagged = np.asarray(lagged, dtype=float)
    c0, c1, c2 = lagged[0], lagged[1:5].mean(axis=0), lagged[5:9].mean(axis=0)
    total0, total1, total2 = c0.sum(), c1.sum(), c2.sum()
    excess = total0 - (2 * total1 - total2)
    sharp = total0 - total1 > _SPIKE * abs(total1 - total2)
    if not (sharp and excess > _SIGNIFICANT * noise):
        return np.zeros_like(c0)
    return c0 - (2 * c1 - c2)


def _lagged(reference: np.ndarray, frame: np.ndarray, dy: int, dx: int) -> float:
    """The correlation at one lag: the sum of reference(p) frame(p + d)."""
    height, width = reference.shape
    ours = reference[max(0, -dy) : height + min(0, -dy), max(0, -dx) : width + min(0, -dx)]
    theirs = frame[max(0, dy) : height + min(0, dy), max(0, dx) : width + min(0, dx)]
    return float(np.vdot(ours, theirs))


def spike(correlation: Callable[[int, int], np.ndarray], ours, theirs) -> np.ndarray:
    """`spike_excess` of ``n`` parts of two frames, each part's correlation at a lag
    ``(dy, dx)`` given by ``correlation`` (n values), at each of `SPIKE_LAGS`.

    ``ours`` and ``theirs`` are the parts' pixels at zero lag, which give the noise
    of their summed correlation at one lag.
    """
    lagged = np.array([correlation(dy, dx) for dy, dx in SPIKE_LAGS])
    noise = math.sqrt(float(np.vdot(ours**2, theirs**2)))
    return spike_excess(lagged, noise)


def detector_spike(reference: np.ndarray, frame: np.ndarray) -> float:
    """The detector's share of the two whole frames' zero-lag correlation (0: none seen)."""
    if min(reference.shape) < 5:
        return 0.0
    return float(spike(lambda dy, dx: [_lagged(reference, frame, dy, dx)], reference, frame)[0])
