"""Sub-pixel position of a correlation peak.

Three estimators are offered; ``benchmarks/bench_subpixel.py`` measures their
systematic error. The default, ``fourier``, evaluates the band-limited
interpolant of the correlation (its Fourier series) and its derivatives exactly,
and finds the maximum with Newton steps: no bias from fitting a parabola to a
peak that is not one.
"""

from __future__ import annotations

import numpy as np
from scipy import fft

__all__ = [
    "FourierSeries",
    "fourier_peak",
    "fourier_shift",
    "gaussian_peak",
    "parabola_peak",
]

_NEWTON_STEPS = 12
_TOLERANCE = 1e-6
_FINE = 64  # see _phases


def parabola_peak(left: float, centre: float, right: float) -> float:
    """Offset from the centre sample of the vertex of a parabola through 3 samples."""
    denominator = left - 2.0 * centre + right
    if denominator >= 0:
        return 0.0
    return float(np.clip(0.5 * (left - right) / denominator, -0.5, 0.5))


def gaussian_peak(left: float, centre: float, right: float) -> float:
    """Offset of the vertex of a Gaussian through 3 samples (parabola of logs)."""
    if min(left, centre, right) <= 0:
        return parabola_peak(left, centre, right)
    return parabola_peak(np.log(left), np.log(centre), np.log(right))


class FourierSeries:
    """A real Fourier series, ready to be evaluated with its derivatives at any lag.

    The series is ``c(s) = sum(weight * Re(spectrum * exp(1j * omega * s)))``
    with ``omega[k] = k * omega[1]`` (the frequencies of a real FFT); `at` gives its
    value and derivatives without an exponential per term: with ``k = 64 q + r``,
    ``exp(1j * omega[k] * s)`` is a coarse phase (of ``q``) times a fine one (of
    ``r``), so the three sums are two small matrix products, accurate to rounding.
    """

    def __init__(self, spectrum: np.ndarray, omega: np.ndarray, weight: np.ndarray):
        step = float(omega[1]) if spectrum.size > 1 else 0.0
        coarse = -(-spectrum.size // _FINE)
        weighted = spectrum * weight
        slope = weighted * omega  # the slope is minus the imaginary part
        terms = np.zeros((3, coarse * _FINE), dtype=complex)
        terms[:, : spectrum.size] = (weighted, slope, slope * omega)  # curvature: minus real
        self._terms = terms.reshape(3, coarse, _FINE)
        self._fine = 1j * step * np.arange(_FINE)
        self._coarse = 1j * step * _FINE * np.arange(coarse)

    def at(self, lag: float) -> tuple[float, float, float]:
        """Value, first and second derivative of the series at ``lag``."""
        sums = (self._terms @ np.exp(lag * self._fine)) @ np.exp(lag * self._coarse)
        return float(sums[0].real), float(-sums[1].imag), float(-sums[2].real)


def fourier_peak(
    spectrum: np.ndarray, omega: np.ndarray, weight: np.ndarray, start: float
) -> tuple[float, float, float]:
    """Maximise the Fourier series near ``start`` by Newton steps.

    Returns
    -------
    lag, value, curvature : float
        Position of the maximum, the series there and its second derivative.
        ``lag`` is NaN when the maximum is not within one sample of ``start``.
    """
    series = FourierSeries(spectrum, omega, weight)
    lag = float(start)
    for _ in range(_NEWTON_STEPS):
        value, slope, curvature = series.at(lag)
        step = -slope / curvature if curvature < 0 else 0.5 * np.sign(slope)
        step = float(np.clip(step, -0.5, 0.5))
        lag += step
        if abs(lag - start) > 1.0:
            return float("nan"), value, curvature
        if abs(step) < _TOLERANCE:
            # converged: the value and curvature a step of < 1e-6 px back are the
            # same to ~1e-6 relative (no need to evaluate the series again)
            return lag, value, curvature
    value, _, curvature = series.at(lag)
    return lag, value, curvature


def fourier_shift(signal: np.ndarray, shift: float, axis: int = -1) -> np.ndarray:
    """Move ``signal`` by ``shift`` samples along ``axis`` (band-limited, zero-padded,
    not circular); every line of a 2-D array along that axis at once."""
    n = signal.shape[axis]
    size = fft.next_fast_len(2 * n, real=True)
    spectrum = fft.rfft(signal, size, axis=axis)
    phases = _phases(2.0 * np.pi / size, spectrum.shape[axis], -shift)
    along = [np.newaxis] * signal.ndim
    along[axis] = slice(None)
    moved = fft.irfft(spectrum * phases[tuple(along)], size, axis=axis)
    keep = [slice(None)] * signal.ndim
    keep[axis] = slice(0, n)
    return moved[tuple(keep)]


def _phases(step: float, count: int, lag: float) -> np.ndarray:
    """``exp(1j * step * k * lag)`` for ``k = 0 .. count - 1``.

    These complex exponentials cost most of a Newton step of `fourier_peak`:
    with ``k = 64 q + r`` each is the product of one of 64 fine phases and one
    of ``count / 64`` coarse ones, which is accurate to rounding and costs a
    fifth of ``np.exp`` on every ``k``.
    """
    fine = np.exp(1j * (lag * step) * np.arange(_FINE))
    coarse = np.exp(1j * (lag * step * _FINE) * np.arange(-(-count // _FINE)))
    return np.multiply.outer(coarse, fine).ravel()[:count]
