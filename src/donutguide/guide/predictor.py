"""Learning the mount's own error from the guiding history, and predicting it.

The error the mount would have without guiding is the measured shift less the
corrections already applied. It is fitted with a straight line (drift) plus,
where the data show one, a periodic term of two harmonics (the worm's periodic
error): a small least-squares harmonic model, like PHD2's predictive PEC. Each value
is an exposure's mean, taken at its middle, so the fit at the middle of the coming
exposure is what the next correction must cancel (averaging the fit over the exposure
again would shrink the periodic term a second time). Each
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
_PERIODIC_POINTS = 2 * _HARMONICS + 4  # points before a fit with a period is made
# s: the period is searched for again after this long: each frame at the usual cadences,
# every few at fast ones (a search fits 120 periods to the whole window at once, in one
# set of normal equations each: a fifth of the time of a fit per period, ~30 ms with a
# half-hour of 1 s frames on a busy two-core machine)
_SEARCH_EVERY = 5.0
_CANDIDATES = 120  # periods tried, evenly spaced in their logarithm
_NEARLY = 0.01  # half the period found, explaining all but this fraction as much, is taken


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


def _fitted_mean(
    t: np.ndarray, v: np.ndarray, s: np.ndarray, period: float | None, within: tuple
) -> tuple[float, float]:
    """The fit's mean over the interval ``within`` (start, end), and its residual's RMS."""
    design = _design(t, period, t[-1])
    coefficients = _weighted_fit(design, v, s)
    spread = float(np.sqrt(np.mean((v - design @ coefficients) ** 2)))
    moment = np.array([0.5 * (within[0] + within[1])])
    return float((_design(moment, period, t[-1]) @ coefficients)[0]), spread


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
        """The error fitted for an exposure over ``[start, end]`` (the fit at its middle:
        the values fitted are exposures' means).

        With a period: drift plus harmonics over the whole window. Without one
        yet: a straight line through the last few points (the local trend).
        """
        t, v, s = np.array(self.times), np.array(self.values), np.array(self.sigmas)
        period = self.found if self.found and t.size >= _PERIODIC_POINTS else None
        if period is None:
            t, v, s = t[-_LOCAL:], v[-_LOCAL:], s[-_LOCAL:]
        mean, self.spread = _fitted_mean(t, v, s, period, (start, end))
        return mean

    def hindcast(self, count: int, exposure: float) -> np.ndarray:
        """The errors the periodic fit (with the period found now) would have made on each
        of the last ``count`` frames held, each predicted from the frames before it only
        (as a mean over an ``exposure`` about its time); fewer where too few came before."""
        t, v, s = np.array(self.times), np.array(self.values), np.array(self.sigmas)
        if not self.found:
            return np.zeros(0)
        half = 0.5 * exposure
        return np.array(
            [
                v[j] - _fitted_mean(t[:j], v[:j], s[:j], self.found, (t[j] - half, t[j] + half))[0]
                for j in range(max(_PERIODIC_POINTS, t.size - count), t.size)
            ]
        )

    def _search(self) -> float | None:
        """The period whose harmonic fit leaves the least residual, if it helps much."""
        t, v = np.array(self.times), np.array(self.values)
        span = t[-1] - t[0] if t.size else 0.0
        low, high = self.periods
        high = min(high, span / 1.0)
        if t.size < 10 or high <= low:
            return None
        periods = np.geomspace(low, high, _CANDIDATES)
        left, base = _harmonic_residuals(t, v, periods)
        best = int(np.argmin(left))
        if left[best] >= 0.5 * base:
            return None
        # twice the period has the period among its harmonics: its half, when that
        # explains nearly as much, is the period
        half = np.abs(np.log(periods / (0.5 * periods[best]))) < 0.05
        if np.any(half):
            shorter = int(np.flatnonzero(half)[np.argmin(left[half])])
            if left[shorter] <= left[best] + _NEARLY * (base - left[best]):
                best = shorter
        return _vertex(periods, left, best)


def _vertex(periods: np.ndarray, left: np.ndarray, best: int) -> float:
    """The period at the least residual, between the candidates: the vertex of the
    parabola (in the period's logarithm) through the best and its neighbours."""
    if not 0 < best < periods.size - 1:
        return float(periods[best])
    below, at, above = left[best - 1 : best + 2]
    curvature = below - 2.0 * at + above
    if curvature <= 0:
        return float(periods[best])
    step = math.log(periods[best + 1] / periods[best])
    return float(periods[best] * math.exp(0.5 * step * (below - above) / curvature))


def _harmonic_residuals(
    t: np.ndarray, v: np.ndarray, periods: np.ndarray
) -> tuple[np.ndarray, float]:
    """The residual sum of squares of the fit of drift and harmonics with each of
    ``periods`` (all at once), and that of the drift alone.

    The drift's line is fitted first; the harmonics then fit what it leaves, in normal
    equations made of the harmonics less their own lines (the same fit as all the
    columns together, and well scaled).
    """
    line, _ = np.linalg.qr(_design(t, None, t[-1]))
    left = v - line @ (line.T @ v)
    base = float(left @ left)
    phase = 2.0 * math.pi * t[None, :] / periods[:, None]
    cos, sin = np.cos(phase), np.sin(phase)
    rows = [cos, sin]
    for _ in range(1, _HARMONICS):  # the next harmonic from the last (angle sums)
        c, s = rows[-2], rows[-1]
        rows += [c * cos - s * sin, s * cos + c * sin]
    harmonics = np.stack(rows, axis=1)  # (period, column, time)
    along = harmonics @ line  # their parts along the line's columns
    normal = harmonics @ np.swapaxes(harmonics, 1, 2) - along @ np.swapaxes(along, 1, 2)
    right = harmonics @ left
    ridge = 1e-10 * np.trace(normal, axis1=1, axis2=2)[:, None, None] * np.eye(normal.shape[1])
    explained = np.sum(right * np.linalg.solve(normal + ridge, right[..., None])[..., 0], axis=1)
    return base - explained, base
