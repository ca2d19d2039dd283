"""Cross-correlation of one projection with the reference's, by FFT.

Both projections are tapered at their ends and zero-padded to at least twice
their length, so the correlation is linear: stars never correlate across the
frame edges. The reference's spectrum is computed once.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy import fft

from donutguide.measure.coarse.subpixel import fourier_peak, gaussian_peak, parabola_peak

__all__ = ["AxisCorrelation", "AxisMatch", "AxisReference", "frequencies", "taper"]

_CANDIDATES = 3


@dataclass(frozen=True)
class AxisCorrelation:
    """A frame's projection correlated with the reference's along one axis.

    ``candidates`` are integer lags of the highest peaks of the overlap-
    normalised correlation, best first.
    """

    spectrum: np.ndarray
    cross: np.ndarray
    correlation: np.ndarray | None
    candidates: np.ndarray
    significance: float


@dataclass(frozen=True)
class AxisMatch:
    """Result along one axis: star motion, its uncertainty and the peak quality.

    ``at_edge``: the peak lies at the edge of the search (``reach`` px), where the
    stars may have moved further; a shift that is not finite found no peak there.
    """

    shift: float
    sigma: float
    significance: float
    amplitude: float
    at_edge: bool = False
    reach: int = 0


def taper(length: int, most: int) -> np.ndarray:
    """Weights that are 1 inside and fall as a half cosine over the outer quarters.

    A star that crosses the end of a projection between reference and frame
    is cut differently in each; fading the ends keeps it from pulling the
    peak. The ramps are a quarter of the length, at most ``most`` px. Measured on
    rendered fields, ramps of a quarter of the length (at most 128 px) hold the
    noise-free error to < 0.005 px with stars crossing the edges, for a loss of ~4 %
    in precision.
    """
    width = min(most, length // 4)
    window = np.ones(length)
    if width > 0:
        ramp = 0.5 - 0.5 * np.cos(np.pi * (np.arange(width) + 0.5) / width)
        window[:width] = ramp
        window[-width:] = ramp[::-1]
    return window


@lru_cache(maxsize=32)
def _window(length: int, edge: int) -> np.ndarray:
    window = taper(length, edge)
    window.flags.writeable = False
    return window


@lru_cache(maxsize=32)
def frequencies(size: int, lowpass: float | None):
    """Angular frequencies, real-FFT weights and the low-pass weight for ``size``."""
    k = np.arange(size // 2 + 1)
    omega = 2.0 * np.pi * k / size
    weight = np.full(k.size, 2.0)
    weight[0] = 1.0
    if size % 2 == 0:
        weight[-1] = 1.0
    weight /= size
    low = np.ones(k.size) if lowpass is None else np.exp(-(((k / size) / lowpass) ** 2))
    for array in (omega, weight, low):
        array.flags.writeable = False
    return omega, weight, low


@lru_cache(maxsize=32)
def _root(size: int, lowpass: float | None) -> np.ndarray:
    """Square root of the low-pass weight of `frequencies` (it filters each projection)."""
    root = np.sqrt(frequencies(size, lowpass)[2])
    root.flags.writeable = False
    return root


class AxisReference:
    """The reference projection along one axis, ready to be matched.

    Parameters
    ----------
    projection : ndarray
        Background-subtracted reference projection.
    noise : float
        Standard deviation of the noise of one element of it.
    max_shift : float or None
        Largest shift searched for; None: half the length.
    estimator : str
        ``"fourier"``, ``"parabola"`` or ``"gaussian"``.
    lowpass : float or None
        Frequency (cycles per pixel) at which the cross-power spectrum is
        weighted down by 1/e (a Gaussian weight); None: no weighting.
    edge : int
        Longest taper at each end, in pixels (see `taper`).
    search : bool
        Prepare for `correlate` (a search over lags); False when only
        `refine_near_zero` will be used.
    """

    def __init__(
        self,
        projection: np.ndarray,
        noise: float,
        max_shift: float | None,
        estimator: str,
        lowpass: float | None,
        edge: int = 32,
        search: bool = True,
    ):
        n = projection.size
        self.length = n
        self.window = _window(n, edge)
        self.size = fft.next_fast_len(n + min(n, 2 * self._pad(max_shift, n)), real=True)
        spectrum = fft.rfft(self._windowed(projection), self.size)
        self.noise = noise
        limit = n // 2 if max_shift is None else int(min(n - 1, np.floor(max_shift)))
        self.max_lag = max(1, limit)
        self.estimator = estimator
        self.omega, self.weight, self.filter = frequencies(self.size, lowpass)
        self.root_filter = _root(self.size, lowpass)
        self.conjugate = np.conj(spectrum) * self.filter
        self.energy = float(np.dot(self.weight, np.abs(spectrum) ** 2 * self.filter))
        self.slope_power = self._slope_power(spectrum)
        if search:
            self.null_spread = float(
                np.sqrt(np.dot(self.weight, np.abs(spectrum * self.filter) ** 2))
            )
            self._prepare_search(self._filtered_energy(spectrum))

    def _prepare_search(self, cumulative: np.ndarray) -> None:
        """Lags to search, and the reference's part of the overlap energy at each.

        Neither depends on the frame, so both are made once.
        """
        n = self.length
        self.lags = np.arange(-self.max_lag, self.max_lag + 1)
        low, high = np.maximum(0, -self.lags), np.minimum(n, n - self.lags)
        self.reference_overlap = cumulative[high] - cumulative[low]
        self.frame_span = (low + self.lags, high + self.lags)

    @staticmethod
    def _pad(max_shift: float | None, n: int) -> int:
        """Zeros to add so that lags up to the search range never wrap around."""
        return n if max_shift is None else int(np.ceil(max_shift)) + 32

    def _windowed(self, projection: np.ndarray) -> np.ndarray:
        """Tapered projection with its weighted mean removed.

        Star light gives a projection a positive mean; left in, it would add a
        triangular pedestal to the correlation whose slope pulls the peak
        towards zero shift.
        """
        level = np.dot(self.window, projection) / self.window.sum()
        return (projection - level) * self.window

    def _filtered_energy(self, spectrum: np.ndarray) -> np.ndarray:
        """Cumulative energy of the filtered projection, sample by sample."""
        filtered = fft.irfft(spectrum * self.root_filter, self.size)[: self.length]
        return _cumulative_energy(filtered)

    def _slope_power(self, spectrum: np.ndarray) -> float:
        """Sum of the squared derivative of the filtered projection."""
        return float(np.dot(self.weight * self.omega**2, np.abs(spectrum * self.filter) ** 2))

    def correlate(self, projection: np.ndarray, noise: float) -> AxisCorrelation:
        """Correlate ``projection`` with the reference; rank the candidate lags.

        ``noise`` is that of one element of ``projection``; the significance of
        the best peak is its height over what noise alone would give.
        """
        spectrum, cross = self._spectra(projection)
        correlation = fft.irfft(cross, self.size)
        lags = self.lags
        values = correlation[lags]
        cumulative = self._filtered_energy(spectrum)
        low, high = self.frame_span
        overlap = self.reference_overlap * (cumulative[high] - cumulative[low])
        normalised = values / np.sqrt(np.maximum(overlap, 1e-300))
        peaks = _local_maxima(normalised)
        ranked = peaks[np.argsort(normalised[peaks])[::-1][:_CANDIDATES]]
        if ranked.size == 0:
            ranked = np.array([int(np.argmax(normalised))])
        spread = noise * self.null_spread
        significance = float(values[ranked[0]] / spread) if spread > 0 else float("inf")
        return AxisCorrelation(spectrum, cross, correlation, lags[ranked], significance)

    def refine_near_zero(self, projection: np.ndarray, noise: float) -> AxisMatch:
        """Refine a shift known to be within a pixel of zero (no search)."""
        spectrum, cross = self._spectra(projection)
        correlation = None if self.estimator == "fourier" else fft.irfft(cross, self.size)
        found = AxisCorrelation(spectrum, cross, correlation, np.array([0]), float("nan"))
        return self.refine(found, 0, noise)

    def _spectra(self, projection: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        spectrum = fft.rfft(self._windowed(projection), self.size)
        return spectrum, self.conjugate * spectrum

    def refine(self, found: AxisCorrelation, start: int, noise: float) -> AxisMatch:
        """Sub-pixel peak near the integer lag ``start``, with its uncertainty."""
        if self.estimator == "fourier":
            lag, value, curvature = fourier_peak(found.cross, self.omega, self.weight, start)
        else:
            lag, value, curvature = self._three_point(found.correlation, start)
        amplitude = value / self.energy if self.energy > 0 else float("nan")
        spread = np.sqrt(
            noise**2 * self.slope_power + self.noise**2 * self._slope_power(found.spectrum)
        )
        sigma = float(spread / abs(curvature)) if curvature < 0 else float("inf")
        at_edge = abs(start) >= self.max_lag
        return AxisMatch(
            float(lag), sigma, found.significance, float(amplitude), at_edge, int(self.max_lag)
        )

    def _three_point(self, correlation: np.ndarray, start: int) -> tuple[float, float, float]:
        left, centre, right = (float(correlation[start + d]) for d in (-1, 0, 1))
        fit = parabola_peak if self.estimator == "parabola" else gaussian_peak
        return start + fit(left, centre, right), centre, left - 2.0 * centre + right


def _local_maxima(values: np.ndarray) -> np.ndarray:
    """Indices of samples higher than both neighbours (ends count if higher than one)."""
    padded = np.concatenate(([-np.inf], values, [-np.inf]))
    return np.flatnonzero((values > padded[:-2]) & (values >= padded[2:]))


def _cumulative_energy(values: np.ndarray) -> np.ndarray:
    """Running sum of squares with a leading zero: energy of [a, b) is c[b] - c[a]."""
    return np.concatenate(([0.0], np.cumsum(values * values)))
