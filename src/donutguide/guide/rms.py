"""The guiding RMS, PHD2's way, for every place that tells it.

PHD2's graph and its log viewer give, per axis, the standard deviation of the
stars' distances from the lock (the population's: about their mean, over N), and
as the total the two axes' in quadrature. The frames counted are those guided on:
trusted, corrected from (not held back, not while paused, looping or stopped) and
not settling (a dither's jump is not guiding error). The console's summary, the
monitor (RA/Dec along the mount's axes, or x/y in the frame), its replay of a log
and the logs all take it from here.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

__all__ = ["counted", "guide_rms"]


def counted(used: bool, settling: bool) -> bool:
    """Whether a trusted frame counts in the RMS: corrected from, and not settling."""
    return bool(used) and not settling


def _spread(values: list[float]) -> float | None:
    return float(np.std(values)) if len(values) >= 2 else None


def guide_rms(pairs: Iterable[tuple[float | None, float | None]]) -> dict:
    """PHD2's RMS of distances ``(first, second)`` (RA, Dec px; or x, y), one pair a
    frame counted (see `counted`; pairs with a missing number are left out).

    Returns ``count`` (frames), ``first`` and ``second`` (each axis's standard
    deviation) and ``total`` (their quadrature); None where fewer than two frames.
    """
    kept = [
        (float(a), float(b))
        for a, b in pairs
        if a is not None and b is not None and math.isfinite(a) and math.isfinite(b)
    ]
    first = _spread([a for a, _ in kept])
    second = _spread([b for _, b in kept])
    total = math.hypot(first, second) if first is not None and second is not None else None
    return {"count": len(kept), "first": first, "second": second, "total": total}
