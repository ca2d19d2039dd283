"""Atmospheric image motion: the random tip-tilt that seeing gives a small telescope.

The whole image of a star moves as the turbulence above the aperture tilts the
wavefront. Its instantaneous RMS per axis is Kolmogorov's G-tilt,
``0.42 (lambda / D) (D / r0)^(5/6)`` (``r0`` the Fried parameter of the seeing FWHM,
``r0 = 0.98 lambda / FWHM``), lowered by a finite outer scale; in time it is modelled as
a sum of Ornstein-Uhlenbeck processes (correlation times from a fraction of a second
to ~10 s: the turbulence's crossing time and the slower ground layer). An exposure sees
the mean over its duration, so the motion averages down as exposures lengthen:
~0.3" RMS at 1-2 s on a 0.2 m telescope in 2" seeing, ~0.1" at 60 s.

`Atmosphere.mean` is exact for any window: the process is drawn on a fine grid (in
chunks, as far as it is asked for) and integrated.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.signal import lfilter

__all__ = ["Atmosphere", "tilt_rms"]

_WAVELENGTH = 550e-9  # m
_ARCSEC = math.pi / (180.0 * 3600.0)  # radians
_CHUNK = 600.0  # s of the process drawn at a time


def _averaged(tau: float, exposure: float) -> float:
    """Variance left by averaging a unit-variance OU process (time constant tau) over T."""
    if exposure <= 0.0:
        return 1.0
    x = exposure / tau
    return 2.0 / x * (1.0 - (1.0 - math.exp(-x)) / x)


@dataclass(frozen=True)
class Atmosphere:
    """Tip-tilt image motion for a given seeing and aperture.

    Parameters
    ----------
    seeing : float
        Seeing FWHM, arcsec (at 550 nm).
    aperture : float
        Telescope aperture, m.
    outer_scale_factor : float
        Fraction of Kolmogorov's tilt RMS a finite outer scale leaves (0.7 for ~20 m).
    taus : tuple of float
        Correlation times of the components, s.
    weights : tuple of float
        Their shares of the variance (they are normalised).
    seed : int
        Seed of the random process (one per night).
    """

    seeing: float = 2.0
    aperture: float = 0.2
    outer_scale_factor: float = 0.7
    taus: tuple[float, ...] = (0.1, 1.0, 10.0)
    weights: tuple[float, ...] = (0.5, 0.35, 0.15)
    seed: int = 0
    _state: dict = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        if not (self.seeing > 0 and self.aperture > 0 and self.outer_scale_factor > 0):
            msg = (
                f"seeing, aperture and outer_scale_factor must be positive, got {self.seeing!r}, "
                f"{self.aperture!r} and {self.outer_scale_factor!r}"
            )
            raise ValueError(msg)
        if len(self.taus) != len(self.weights) or min(self.taus, default=0) <= 0:
            msg = f"taus {self.taus} and weights {self.weights}: expected as many, taus > 0"
            raise ValueError(msg)

    def instantaneous_rms(self) -> float:
        """RMS per axis of the image motion at one instant, arcsec."""
        r0 = 0.98 * _WAVELENGTH / (self.seeing * _ARCSEC)
        tilt = 0.42 * (_WAVELENGTH / self.aperture) * (self.aperture / r0) ** (5.0 / 6.0)
        return self.outer_scale_factor * tilt / _ARCSEC

    def rms(self, exposure: float) -> float:
        """RMS per axis of the motion averaged over an exposure of ``exposure`` s, arcsec."""
        total = sum(self.weights)
        variance = sum(
            w / total * _averaged(tau, exposure)
            for tau, w in zip(self.taus, self.weights, strict=True)
        )
        return self.instantaneous_rms() * math.sqrt(variance)

    def mean(self, start: float, end: float) -> tuple[float, float]:
        """Mean image motion (ra, dec) over ``[start, end]``, arcsec on the sky."""
        if end <= start:
            end = start + self._step()
        self._extend(end)
        state = self._state
        grid, integral = state["grid"], state["integral"]
        values = [
            (np.interp(end, grid, integral[k]) - np.interp(start, grid, integral[k]))
            / (end - start)
            for k in (0, 1)
        ]
        return float(values[0]), float(values[1])

    def _step(self) -> float:
        return min(self.taus) / 5.0

    def _extend(self, until: float) -> None:
        """Draw the process on its grid up to ``until`` s (and keep its running integral)."""
        state = self._state
        if not state:
            state.update(
                grid=np.zeros(1),
                integral=np.zeros((2, 1)),
                last=None,
                chunks=0,
            )
        dt = self._step()
        total = sum(self.weights)
        sigma = self.instantaneous_rms()
        while state["grid"][-1] < until:
            rng = np.random.default_rng((self.seed, state["chunks"]))
            n = round(_CHUNK / dt)
            values = np.zeros((2, n))
            last = state["last"]
            ends = []
            for k, (tau, weight) in enumerate(zip(self.taus, self.weights, strict=True)):
                rho = math.exp(-dt / tau)
                scale = sigma * math.sqrt(weight / total)
                kicks = rng.standard_normal((2, n)) * scale * math.sqrt(1.0 - rho**2)
                start = rng.standard_normal(2) * scale if last is None else last[k]
                series, _ = lfilter([1.0], [1.0, -rho], kicks, axis=1, zi=(rho * start)[:, None])
                values += series
                ends.append(series[:, -1])
            state["last"] = ends
            grid = state["grid"][-1] + dt * np.arange(1, n + 1)
            integral = state["integral"][:, -1:] + dt * np.cumsum(values, axis=1)
            state["grid"] = np.concatenate([state["grid"], grid])
            state["integral"] = np.concatenate([state["integral"], integral], axis=1)
            state["chunks"] += 1


def tilt_rms(seeing: float, aperture: float, exposure: float) -> float:
    """RMS per axis (arcsec) of the image motion an exposure sees, with the default model."""
    return Atmosphere(seeing=seeing, aperture=aperture).rms(exposure)
