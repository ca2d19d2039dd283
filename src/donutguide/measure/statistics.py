"""Medians of small arrays, for a fraction of the cost of ``np.median``.

A measurement takes a dozen medians of a few thousand values or fewer; most of
what ``np.median`` costs on those is its generality (axes, dtypes, output
arrays), ~20 us a call. These give the same values, NaN included (a NaN
anywhere gives NaN, as ``np.median`` does), for float arrays.
"""

from __future__ import annotations

import numpy as np

__all__ = ["median", "robust_spread", "row_medians"]

# the spread of normal noise from its median absolute deviation
MAD_TO_SIGMA = 1.4826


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
