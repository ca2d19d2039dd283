"""Wind gusts: brief shoves of the telescope, at random times, mostly from one side.

Each gust pushes the image along the wind's direction (with some spread) and lets it
come back: a raised-cosine bump a few seconds long. Gusts arrive as a Poisson process;
their sizes are exponentially distributed about a mean.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["Gusts"]

_SAMPLE = 0.25  # s between the moments an exposure's mean is taken over


@dataclass(frozen=True)
class Gusts:
    """Gusts of wind shaking the telescope (image motion, arcsec on the sky).

    Parameters
    ----------
    per_hour : float
        Mean number of gusts an hour.
    size : float
        Mean peak displacement of a gust, arcsec.
    duration : (float, float)
        Shortest and longest gust, s (uniformly distributed).
    direction : float
        The wind's direction on the sky, degrees from +RA towards +Dec.
    spread : float
        RMS scatter of a gust's direction about it, degrees.
    hours : float
        How long a night the gusts are drawn for.
    seed : int
        Seed of the gusts.
    """

    per_hour: float = 20.0
    size: float = 1.0
    duration: tuple[float, float] = (2.0, 8.0)
    direction: float = 30.0
    spread: float = 25.0
    hours: float = 24.0
    seed: int = 0
    _drawn: dict = field(default_factory=dict, compare=False, repr=False)

    def _gusts(self) -> dict:
        if not self._drawn:
            rng = np.random.default_rng(self.seed)
            count = rng.poisson(self.per_hour * self.hours)
            angle = np.radians(self.direction + self.spread * rng.standard_normal(count))
            size = rng.exponential(self.size, count)
            self._drawn.update(
                start=np.sort(rng.uniform(0.0, self.hours * 3600.0, count)),
                length=rng.uniform(*self.duration, count),
                ra=size * np.cos(angle),
                dec=size * np.sin(angle),
            )
        return self._drawn

    def at(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Displacement (ra, dec) in arcsec at time(s) ``t`` (s)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        gusts = self._gusts()
        ra, dec = np.zeros_like(t), np.zeros_like(t)
        longest = self.duration[1]
        first = np.searchsorted(gusts["start"], t.min() - longest)
        last = np.searchsorted(gusts["start"], t.max())
        for k in range(first, last):
            into = (t - gusts["start"][k]) / gusts["length"][k]
            bump = np.where((into > 0) & (into < 1), 0.5 * (1 - np.cos(2 * math.pi * into)), 0.0)
            ra += gusts["ra"][k] * bump
            dec += gusts["dec"][k] * bump
        return ra, dec

    def mean(self, start: float, end: float) -> tuple[float, float]:
        """Mean displacement (ra, dec) over an exposure ``[start, end]``, arcsec."""
        count = max(2, math.ceil((end - start) / _SAMPLE))
        moments = start + (np.arange(count) + 0.5) * (end - start) / count
        ra, dec = self.at(moments)
        return float(ra.mean()), float(dec.mean())
