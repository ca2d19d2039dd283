"""Measures of a star's open-loop motion: noise floor, band RMS, drift, a periodic term.

Used by the guiding assistant and by the comparison of simulated with real nights. All
take times in seconds and positions in any one unit (px or arcsec) and return that unit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "PeriodicTerm",
    "band_rms",
    "detrended",
    "drift_per_minute",
    "high_pass_rms",
    "noise_floor",
    "periodic_term",
]

_SIGNIFICANT = 25.0  # peak power over the median power for a periodic term to count


def noise_floor(values: np.ndarray) -> float:
    """The frame-to-frame scatter: RMS of successive differences over sqrt(2)."""
    steps = np.diff(np.asarray(values, dtype=float))
    return float(np.std(steps) / math.sqrt(2.0)) if steps.size > 1 else math.nan


def drift_per_minute(times: np.ndarray, values: np.ndarray) -> float:
    """The slope of a straight line fitted to the positions, per minute."""
    return float(np.polyfit(np.asarray(times) / 60.0, np.asarray(values), 1)[0])


def detrended(times: np.ndarray, values: np.ndarray, degree: int = 1) -> np.ndarray:
    """The positions less a fitted polynomial (a straight line: the drift)."""
    times, values = np.asarray(times, dtype=float), np.asarray(values, dtype=float)
    fit = np.polyfit(times - times.mean(), values, degree)
    return values - np.polyval(fit, times - times.mean())


def high_pass_rms(values: np.ndarray, exposure: float, cutoff: float = 1.0) -> float:
    """PHD2's guiding assistant's high-pass RMS (its one-pole filter, cutoff in s)."""
    alpha = cutoff / (cutoff + max(1.0, exposure))
    values = np.asarray(values, dtype=float)
    out = np.empty_like(values)
    out[0], previous = values[0], values[0]
    for k in range(1, values.size):
        out[k] = alpha * (out[k - 1] + values[k] - previous)
        previous = values[k]
    return float(np.std(out, ddof=1)) if values.size > 1 else math.nan


def _uniform(times: np.ndarray, values: np.ndarray) -> tuple[float, np.ndarray]:
    times, values = np.asarray(times, dtype=float), np.asarray(values, dtype=float)
    step = float(np.median(np.diff(times)))
    grid = np.arange(times[0], times[-1], step)
    return step, np.interp(grid, times, values)


def band_rms(times: np.ndarray, values: np.ndarray, shortest: float, longest: float) -> float:
    """RMS of the motion with periods between ``shortest`` and ``longest`` seconds.

    The drift (a fitted line) is removed first; the series is put on an even grid at the
    median cadence and filtered by zeroing its Fourier terms outside the band.
    """
    step, even = _uniform(times, detrended(times, values))
    spectrum = np.fft.rfft(even)
    frequency = np.fft.rfftfreq(even.size, step)
    keep = (frequency >= 1.0 / longest) & (frequency <= 1.0 / shortest)
    return float(np.std(np.fft.irfft(np.where(keep, spectrum, 0.0), even.size)))


@dataclass(frozen=True)
class PeriodicTerm:
    """A periodic error found: period (s), amplitude (half peak to peak of its fundamental)
    and its significance (the peak's power over the median power of the periods searched)."""

    period: float
    amplitude: float
    significance: float


def _sine_fit(times: np.ndarray, values: np.ndarray, period: float) -> tuple[float, float]:
    """Amplitude of the best sine of ``period``, fitted with a parabola beside it (the
    drift and its curvature), and the variance the sine explains."""
    phase = 2.0 * math.pi * times / period
    span = max(float(np.ptp(times)), 1e-9)
    u = (times - times.mean()) / span
    basis = np.column_stack([np.sin(phase), np.cos(phase), np.ones_like(times), u, u**2])
    coefficients, *_ = np.linalg.lstsq(basis, values, rcond=None)
    explained = np.var(basis[:, :2] @ coefficients[:2])
    return float(math.hypot(coefficients[0], coefficients[1])), float(explained)


def periodic_term(
    times: np.ndarray, values: np.ndarray, shortest: float = 60.0, cycles: float = 2.0
) -> PeriodicTerm | None:
    """The strongest periodic term whose period is held at least ``cycles`` times.

    Sines of periods from ``shortest`` to the span over ``cycles`` are fitted, each
    beside a parabola (the drift and its curvature, so that neither passes for a period),
    on a fine grid in frequency, and the best refined. None when the span is too short
    or no peak stands out (significance below 25: noise alone makes ~8 over a few
    hundred periods).
    """
    times = np.asarray(times, dtype=float)
    span = float(times[-1] - times[0])
    if span < cycles * shortest:
        return None
    residual = np.asarray(values, dtype=float)
    frequencies = np.linspace(cycles / span, 1.0 / shortest, int(8 * span / shortest) + 8)
    power = np.array([_sine_fit(times, residual, 1.0 / f)[1] for f in frequencies])
    best = int(np.argmax(power))
    significance = float(power[best] / max(np.median(power), 1e-300))
    if significance < _SIGNIFICANT:
        return None
    step = frequencies[1] - frequencies[0]
    fine = np.linspace(frequencies[best] - step, frequencies[best] + step, 41)
    fine = fine[fine > 0]
    explained = [_sine_fit(times, residual, 1.0 / f)[1] for f in fine]
    period = 1.0 / float(fine[int(np.argmax(explained))])
    amplitude, _ = _sine_fit(times, residual, period)
    return PeriodicTerm(period, amplitude, significance)
