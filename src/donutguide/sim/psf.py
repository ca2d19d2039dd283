"""Point-spread functions integrated over square pixels.

Pixel ``(i, j)`` covers ``[j - 0.5, j + 0.5] × [i - 0.5, i + 0.5]``: its centre
has coordinates ``x = j``, ``y = i``. The Gaussian is integrated exactly (erf);
the Moffat profile and the defocused donut are integrated on a finer grid.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy.special import erf

__all__ = ["PSF", "Donut", "Gaussian", "Moffat"]

_SQRT2 = np.sqrt(2.0)
_FWHM_SIGMA = 2.0 * np.sqrt(2.0 * np.log(2.0))


class PSF:
    """A star image of unit flux; subclasses give ``radius`` and ``stamp``."""

    radius: float

    def stamp(self, dx: float, dy: float, half: int) -> np.ndarray:
        """Return the pixel-integrated PSF on ``(2 half + 1)²`` pixels.

        The star sits at ``(dx, dy)`` from the centre of the middle pixel.
        """
        raise NotImplementedError


def _integrated_gaussian(offset: float, sigma: float, half: int) -> np.ndarray:
    edges = np.arange(-half - 0.5, half + 1.0) - offset
    return 0.5 * np.diff(erf(edges / (sigma * _SQRT2)))


@dataclass(frozen=True)
class Gaussian(PSF):
    """Circular Gaussian of the given FWHM in pixels, integrated exactly."""

    fwhm: float

    @property
    def radius(self) -> float:
        return 4.0 * self.fwhm / _FWHM_SIGMA + 2.0

    def stamp(self, dx: float, dy: float, half: int) -> np.ndarray:
        sigma = self.fwhm / _FWHM_SIGMA
        return np.outer(
            _integrated_gaussian(dy, sigma, half), _integrated_gaussian(dx, sigma, half)
        )


class _Radial(PSF):
    """A radial profile integrated by the midpoint rule on a finer grid."""

    oversample: int = 5

    def profile(self, r: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def stamp(self, dx: float, dy: float, half: int) -> np.ndarray:
        n = self.oversample
        fine = (np.arange((2 * half + 1) * n) + 0.5) / n - half - 0.5
        r = np.hypot(fine[None, :] - dx, fine[:, None] - dy)
        image = self.profile(r).reshape(2 * half + 1, n, 2 * half + 1, n).sum(axis=(1, 3))
        return image / self.norm

    @cached_property
    def norm(self) -> float:
        half = int(np.ceil(self.radius))
        n = self.oversample
        fine = (np.arange((2 * half + 1) * n) + 0.5) / n - half - 0.5
        r = np.hypot(fine[None, :], fine[:, None])
        return float(self.profile(r).sum())


@dataclass(frozen=True)
class Moffat(_Radial):
    """Moffat profile of the given FWHM and power ``beta``."""

    fwhm: float
    beta: float = 3.0

    @property
    def radius(self) -> float:
        return 4.0 * self.fwhm + 2.0

    def profile(self, r: np.ndarray) -> np.ndarray:
        alpha = self.fwhm / (2.0 * np.sqrt(2.0 ** (1.0 / self.beta) - 1.0))
        return (1.0 + (r / alpha) ** 2) ** (-self.beta)


@dataclass(frozen=True)
class Donut(_Radial):
    """A defocused star: an annulus with a central obstruction and soft edges.

    Parameters
    ----------
    diameter : float
        Outer diameter in pixels.
    obstruction : float
        Diameter of the central hole as a fraction of the outer diameter.
    softness : float
        Gaussian sigma of the edges, in pixels (seeing blur).
    """

    diameter: float
    obstruction: float = 0.4
    softness: float = 1.0
    oversample: int = 3

    @property
    def radius(self) -> float:
        return 0.5 * self.diameter + 4.0 * self.softness + 2.0

    def profile(self, r: np.ndarray) -> np.ndarray:
        outer = 0.5 * self.diameter
        inner = outer * self.obstruction
        scale = self.softness * _SQRT2
        return 0.5 * (erf((outer - r) / scale) - erf((inner - r) / scale))
