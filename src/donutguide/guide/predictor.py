"""Learning the mount's own error from the guiding history, and predicting it.

The error the mount would have without guiding is the measured shift less the
corrections already applied. It is fitted with a straight line (drift) plus,
where the data show one, a periodic term of two harmonics (the worm's periodic
error): a small least-squares harmonic model, like PHD2's predictive PEC. Its
mean over the coming exposure is what the next correction must cancel. Each
frame weighs by how well it was measured: by one over its measurement's variance
plus the scatter the model leaves beyond the measurements' (seeing, wind), so a
faint frame's noise does not swing the prediction while bright frames are all
weighed alike.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

__all__ = ["Predictor"]

_HARMONICS = 2
_MIN_POINTS = 4
_LOCAL = 5  # points in the local trend used until a period is known
# s: the period is searched for again after this long: each frame at the usual cadences,
# every few at fast ones (a search fits 120 periods to the whole window: ~20 ms with a
# half-hour of 1 s frames, ~110 ms with one of 0.2 s frames)
_SEARCH_EVERY = 5.0


def _design(t: np.ndarray, period: float | None, origin: float) -> np.ndarray:
    columns = [np.ones_like(t), (t - origin) / 3600.0]
    if period:
        for h in range(1, _HARMONICS + 1):
            phase = 2.0 * math.pi * h * t / period
            columns += [np.cos(phase), np.sin(phase)]
    return np.stack(columns, axis=1)


def _local_lines(t: np.ndarray, v: np.ndarray) -> np.ndarray:
    """At each point from the ``_LOCAL``-th on, the straight line through the
    ``_LOCAL`` points before it, extended to it (all the fits at once)."""
    times = sliding_window_view(t[:-1], _LOCAL)
    values = sliding_window_view(v[:-1], _LOCAL)
    mean_t, mean_v = times.mean(axis=1), values.mean(axis=1)
    dt = times - mean_t[:, None]
    slope = np.sum(dt * (values - mean_v[:, None]), axis=1) / np.sum(dt * dt, axis=1)
    return mean_v + slope * (t[_LOCAL:] - mean_t)


def _weighted_fit(design: np.ndarray, values: np.ndarray, sigmas: np.ndarray) -> np.ndarray:
    """Least-squares coefficients, each value weighed by one over its measurement's
    variance plus the scatter the model leaves beyond the measurements' (from a first,
    unweighted fit); equal weights when no value says how well it was measured."""
    coefficients, *_ = np.linalg.lstsq(design, values, rcond=None)
    variance = sigmas**2
    if not np.any(variance > 0):
        return coefficients
    # the scatter beyond the measurements': typical frames', robust to a few faint ones
    left = float(np.median((values - design @ coefficients) ** 2))
    beyond = max(left - float(np.median(variance)), 0.1 * left, 1e-12)
    root = 1.0 / np.sqrt(variance + beyond)
    coefficients, *_ = np.linalg.lstsq(design * root[:, None], values * root, rcond=None)
    return coefficients


@dataclass
class Predictor:
    """Fits ``error(t)`` for one axis and predicts its mean over an interval.

    Parameters
    ----------
    period : float or None
        Periodic-error period in seconds, if known (the worm period). None:
        found from the data once they span 1.5 candidate periods.
    window : float
        Seconds of history used in the fit.
    periods : (float, float)
        Range searched for the period, seconds.
    """

    period: float | None = None
    window: float = 1800.0
    periods: tuple[float, float] = (90.0, 1200.0)
    times: list[float] = field(default_factory=list)
    values: list[float] = field(default_factory=list)
    sigmas: list[float] = field(default_factory=list)
    found: float | None = None
    searched: float = -math.inf  # when the period was last searched for
    spread: float = math.inf

    def add(self, t: float, value: float, sigma: float = 0.0) -> None:
        """Record the uncorrected error ``value`` at time ``t`` (mid-exposure), measured
        to ``sigma`` (same unit)."""
        self.times.append(t)
        self.values.append(value)
        self.sigmas.append(sigma if math.isfinite(sigma) else 0.0)
        while self.times and self.times[0] < t - self.window:
            self.times.pop(0)
            self.values.pop(0)
            self.sigmas.pop(0)
        if self.period:
            self.found = self.period
        elif t - self.searched >= _SEARCH_EVERY:
            self.found, self.searched = self._search(), t

    def reset(self) -> None:
        self.times.clear()
        self.values.clear()
        self.sigmas.clear()
        self.found = None
        self.searched = -math.inf
        self.spread = math.inf

    def ready(self) -> bool:
        """Whether a prediction beats holding the last value.

        With a period: once the history allows the fit. Without one: only if a
        straight line through the last points has predicted the recent points
        much better than "no change" would have (a slow, smooth error).
        """
        if len(self.times) < _MIN_POINTS:
            return False
        if self.found:
            return True
        return self._trend_helps()

    def _trend_helps(self) -> bool:
        t, v = np.array(self.times), np.array(self.values)
        if t.size < _LOCAL + 3:
            return False
        line = _local_lines(t, v) - v[_LOCAL:]
        hold = v[_LOCAL - 1 : -1] - v[_LOCAL:]
        return float(np.sqrt(np.mean(np.square(line)))) < 0.5 * float(
            np.sqrt(np.mean(np.square(hold)))
        )

    def predict(self, start: float, end: float) -> float:
        """Mean of the fitted error over ``[start, end]``.

        With a period: drift plus harmonics over the whole window. Without one
        yet: a straight line through the last few points (the local trend).
        """
        t, v, s = np.array(self.times), np.array(self.values), np.array(self.sigmas)
        period = self.found if self.found and t.size >= 2 * _HARMONICS + 4 else None
        if period is None:
            t, v, s = t[-_LOCAL:], v[-_LOCAL:], s[-_LOCAL:]
        design = _design(t, period, t[-1])
        coefficients = _weighted_fit(design, v, s)
        residual = v - design @ coefficients
        self.spread = float(np.sqrt(np.mean(residual**2)))
        moments = np.linspace(start, end, 5)
        return float(np.mean(_design(moments, period, t[-1]) @ coefficients))

    def _search(self) -> float | None:
        """The period whose harmonic fit leaves the least residual, if it helps much."""
        t, v = np.array(self.times), np.array(self.values)
        span = t[-1] - t[0] if t.size else 0.0
        low, high = self.periods
        high = min(high, span / 1.0)
        if t.size < 10 or high <= low:
            return None
        plain = np.linalg.lstsq(_design(t, None, t[-1]), v, rcond=None)[1]
        base = float(plain[0]) if plain.size else float(np.sum((v - v.mean()) ** 2))
        best, best_period = base, None
        for period in np.geomspace(low, high, 120):
            design = _design(t, period, t[-1])
            if design.shape[1] >= t.size:
                continue
            residual = np.linalg.lstsq(design, v, rcond=None)[1]
            score = float(residual[0]) if residual.size else base
            if score < best:
                best, best_period = score, float(period)
        return best_period if best < 0.5 * base else None
