"""A worm's periodic error: several harmonics whose phase wanders through the night.

A real worm gear's error is not one sine: its harmonics (gear teeth, bearings) add
their own, and the whole pattern slides in phase as the load and temperature change.
The phase here is a random walk (a Wiener process drawn on a 10 s grid and
interpolated), so the period stays the worm's but no fixed template fits a whole night.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["PeriodicError"]

_GRID = 10.0  # s between the phase walk's drawn points
_HORIZON = 48 * 3600.0  # s of phase walk drawn (a night, twice over)


@dataclass(frozen=True)
class PeriodicError:
    """RA periodic error, arcsec on the sky.

    Parameters
    ----------
    amplitude : float
        Amplitude of the fundamental (half its peak to peak), arcsec.
    period : float
        The worm period, s.
    harmonics : tuple of (int, float, float)
        Further terms as (harmonic number, amplitude as a fraction of the fundamental,
        phase in radians).
    phase : float
        Phase of the fundamental at t = 0, radians.
    phase_walk : float
        How far the phase wanders: its RMS change over one hour, radians (0: fixed).
    seed : int
        Seed of the phase walk.
    """

    amplitude: float = 1.0
    period: float = 480.0
    harmonics: tuple[tuple[int, float, float], ...] = (
        (2, 0.3, 0.7),
        (3, 0.12, 2.1),
        (4, 0.06, 4.0),
    )
    phase: float = 0.0
    phase_walk: float = 0.0
    seed: int = 0
    _walk: dict = field(default_factory=dict, compare=False, repr=False)

    def phase_at(self, t: np.ndarray) -> np.ndarray:
        """The fundamental's phase (radians) at times ``t`` (s)."""
        t = np.asarray(t, dtype=float)
        ramp = 2.0 * math.pi * t / self.period + self.phase
        if self.phase_walk <= 0.0:
            return ramp
        if not self._walk:
            rng = np.random.default_rng(self.seed)
            steps = rng.standard_normal(int(_HORIZON / _GRID)) * self.phase_walk
            steps *= math.sqrt(_GRID / 3600.0)
            self._walk["walk"] = np.concatenate([[0.0], np.cumsum(steps)])
        walk = self._walk["walk"]
        return ramp + np.interp(t, _GRID * np.arange(walk.size), walk)

    def at(self, t: float | np.ndarray) -> np.ndarray:
        """The error (arcsec, along RA on the sky) at time(s) ``t`` (s)."""
        phase = self.phase_at(t)
        error = np.sin(phase)
        for number, fraction, offset in self.harmonics:
            error = error + fraction * np.sin(number * phase + offset)
        return self.amplitude * error
