"""The measurement's statistics: medians, the robust spread, the sandwich covariance.

Medians of small arrays cost a fraction of ``np.median``: a measurement takes a
dozen medians of a few thousand values or fewer, and most of what ``np.median``
costs on those is its generality (axes, dtypes, output arrays), ~20 us a call.
These give the same values, NaN included (a NaN anywhere gives NaN, as
``np.median`` does), for float arrays.

The uncertainty of every answer that rests on parts of the frames (the pixels' tiles,
the projections' strips, the 2-D match's tiles) is one cluster-robust sandwich
(`sandwich`): the scatter of the parts' scores, whatever the noise's correlation
within a part, and whatever misfit the model leaves.
"""

from __future__ import annotations

import numpy as np

__all__ = ["MAD_TO_SIGMA", "MOST_LEVERAGE", "median", "robust_spread", "row_medians", "sandwich"]

# the spread of normal noise from its median absolute deviation
MAD_TO_SIGMA = 1.4826
# a part's share of the information counted at most in `sandwich` (its score x5)
MOST_LEVERAGE = 0.8


def median(values: np.ndarray) -> float:
    """Return the median of a non-empty 1-D float array (as ``np.median``)."""
    n = values.size
    half = n // 2
    middle = [half - 1, half] if n % 2 == 0 else [half]
    # the largest value is moved last as well: it is NaN if any value is
    part = np.partition(values, [*middle, n - 1])
    if np.isnan(part[-1]):
        return float("nan")
    if n % 2:
        return float(part[half])
    return float((part[half - 1] + part[half]) / 2)


def row_medians(values: np.ndarray) -> np.ndarray:
    """Return the median of each row of a 2-D float array (as ``np.median(axis=1)``).

    Rows are sorted rather than partitioned: for many short rows one sort is
    several times cheaper than numpy's partition, and the values are the same.
    """
    ordered = np.sort(values, axis=1)
    n = ordered.shape[1]
    medians = (ordered[:, (n - 1) // 2] + ordered[:, n // 2]) / 2
    return np.where(np.isnan(ordered[:, -1]), np.nan, medians)


def robust_spread(values: np.ndarray) -> float:
    """Standard deviation of normal noise from the median absolute deviation."""
    return MAD_TO_SIGMA * median(np.abs(values - median(values)))


def sandwich(
    inverse: np.ndarray,
    scores: np.ndarray,
    free: int,
    *,
    leverage: np.ndarray | None = None,
    centred: bool = False,
) -> np.ndarray:
    """Cluster-robust (sandwich) covariance of a fit from its parts' scores.

    Parameters
    ----------
    inverse : ndarray, shape (k, k)
        The inverse of the fit's normal matrix (or of its Jacobian): the bread.
    scores : ndarray, shape (n, k)
        Each part's score (its contribution to the fit's gradient) where the fit ended.
    free : int
        Parameters fitted: the meat is scaled by ``n / (n - free)`` (at most ``n``).
    leverage : ndarray, shape (n, k), or None
        Each part's share of the information. A part holding much of it pulls the fit
        toward itself, and its score is smaller than its error by that share: each is
        scaled back up by it (the jackknife's correction), at most `MOST_LEVERAGE`.
    centred : bool
        Whether the scores are centred on their mean first.
    """
    if leverage is not None:
        scores = scores / (1.0 - np.clip(leverage, 0.0, MOST_LEVERAGE))
    if centred:
        scores = scores - scores.mean(axis=0)
    n = scores.shape[0]
    return inverse @ (scores.T @ scores * (n / max(n - free, 1))) @ inverse.T
