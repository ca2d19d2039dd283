"""A coarse two-dimensional check of a shift found from 1-D projections.

Projections can be fooled: two unrelated fields whose brightest stars happen to
share a column give a sharp correlation peak. The strip sums keep coarse
information along the other axis; moved by the measured shift (whole pixels
along the strips, interpolated across them), the frame's strips must resemble
the reference's. For another field they do not.
"""

from __future__ import annotations

import numpy as np

from donutguide.measure.clean.background import MIN_STRIPS
from donutguide.measure.clean.projections import Projections

__all__ = ["similarity", "strip_agreement"]


def similarity(reference: Projections, frame: Projections, x: float, y: float) -> float:
    """The smaller strip agreement of the two axes at the shift (x, y) (NaN: too few strips)."""
    if min(reference.strips_x.shape[0], reference.strips_y.shape[0]) < MIN_STRIPS:
        return float("nan")
    agreements = []
    for strips, along, across, width in (
        ("strips_x", x, y, "strip_height"),
        ("strips_y", y, x, "block_width"),
    ):
        strip = getattr(reference, width)
        noise = (
            reference.sky.noise * np.sqrt(strip),
            frame.sky.noise * np.sqrt(getattr(frame, width)),
        )
        agreements.append(
            strip_agreement(
                getattr(reference, strips), getattr(frame, strips), along, across, strip, noise
            )
        )
    return min(agreements)


def strip_agreement(
    reference: np.ndarray,
    frame: np.ndarray,
    along: float,
    across: float,
    strip: int,
    noise: tuple[float, float],
) -> float:
    """Noise-corrected correlation of reference and frame strips after the shift.

    Parameters
    ----------
    reference, frame : ndarray, shape (n_strips, n)
        Background-subtracted projections of consecutive strips.
    along : float
        Shift along the strips (pixels).
    across : float
        Shift across the strips (pixels); ``strip`` pixels make one strip.
    strip : int
        Width of a strip in pixels.
    noise : (float, float)
        Noise of one element of the reference's and of the frame's strips.

    Returns
    -------
    float
        The correlation coefficient that the strips would have without noise:
        near 1 for the same stars, near 0 for another field (at most 1; it may
        be negative or scatter above 0 when the noise dominates). NaN when too
        little overlaps to say.
    """
    n_strips, n = reference.shape
    if not (np.isfinite(along) and np.isfinite(across)):
        return float("nan")
    offset = across / strip
    position = np.arange(n_strips) + offset
    inside = (position >= 0) & (position <= n_strips - 1)
    step = int(np.rint(along))
    low_x, high_x = max(0, -step), min(n, n - step)
    if inside.sum() < 2 or high_x - low_x < 4:
        return float("nan")
    lower = np.floor(position[inside]).astype(int)
    upper = np.minimum(lower + 1, n_strips - 1)
    fraction = (position[inside] - lower)[:, None]
    smoothing = float(np.mean((1 - fraction) ** 2 + fraction**2))
    seen = frame[:, low_x + step : high_x + step]  # only the columns that overlap
    moved = (1 - fraction) * seen[lower] + fraction * seen[upper]
    a = reference[inside, low_x:high_x]
    return _noise_free_correlation(a, moved, noise[0] ** 2, noise[1] ** 2 * smoothing)


def _noise_free_correlation(a: np.ndarray, b: np.ndarray, noise_a: float, noise_b: float):
    """Correlation coefficient of ``a`` and ``b`` with their noise variance taken out.

    ``noise_a`` and ``noise_b`` are the variances of one element's noise. The
    centred sums come from raw sums, without centred copies: the means of
    background-subtracted strips are small, so little is cancelled. The sums
    of products are ``np.einsum``, not ``@``: OpenBLAS would start threads.
    """
    n = a.size
    sum_a, sum_b = a.sum(), b.sum()
    signal_a = np.einsum("ij,ij->", a, a) - sum_a * sum_a / n - n * noise_a
    signal_b = np.einsum("ij,ij->", b, b) - sum_b * sum_b / n - n * noise_b
    if signal_a <= 0 or signal_b <= 0:
        return 0.0
    cross = np.einsum("ij,ij->", a, b) - sum_a * sum_b / n
    return float(min(1.0, cross / np.sqrt(signal_a * signal_b)))
