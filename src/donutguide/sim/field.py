"""Synthetic star fields with known truth, for tests, benchmarks and the simulator.

Shifts come from rendering every star at its shifted position, never from
interpolating an image. A `Detector` carries the fixed pattern (hot pixels, hot
columns, bias banding) that stays the same from frame to frame; cosmic rays and
noise are drawn anew for each frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from donutguide.sim.psf import PSF

__all__ = ["Detector", "Stars", "random_stars", "render", "star_electrons"]


@dataclass(frozen=True)
class Stars:
    """Star positions (pixels, x = column, y = row) and fluxes (electrons)."""

    x: np.ndarray
    y: np.ndarray
    flux: np.ndarray

    def moved(self, dx: float, dy: float) -> Stars:
        """Return the same stars moved by ``(dx, dy)`` pixels."""
        return Stars(self.x + dx, self.y + dy, self.flux)

    def scaled(self, factor: float) -> Stars:
        """Return the same stars with fluxes times ``factor`` (cloud, airmass)."""
        return Stars(self.x, self.y, self.flux * factor)


def random_stars(
    shape: tuple[int, int],
    n: int,
    rng: np.random.Generator,
    *,
    flux: tuple[float, float] = (2e3, 2e6),
    slope: float = 0.7,
    margin: float = -20.0,
) -> Stars:
    """Draw ``n`` stars uniformly over the frame with a power-law flux distribution.

    ``N(> F)`` falls as ``F ** -slope`` between the two fluxes. A negative
    ``margin`` places stars beyond the edges too, as on the sky.
    """
    height, width = shape
    x = rng.uniform(margin, width - 1 - margin, n)
    y = rng.uniform(margin, height - 1 - margin, n)
    low, high = flux
    u = rng.uniform(0.0, 1.0, n)
    f = low * (1.0 - u * (1.0 - (low / high) ** slope)) ** (-1.0 / slope)
    return Stars(x, y, f)


@dataclass(frozen=True)
class Detector:
    """A camera: gain, bias, noise, saturation and a fixed pattern.

    Parameters
    ----------
    shape : (height, width)
    gain : float
        Electrons per ADU.
    bias : float
        Bias level in ADU.
    read_noise : float
        Read noise in electrons.
    full_well : float
        ADU at which pixels saturate (clipped); also the dtype's ceiling.
    hot_pixels : int
        Number of hot pixels (same in every frame).
    hot_columns : int
        Number of hot columns (same in every frame).
    banding : float
        RMS of a bias offset per row, in ADU, the same in every frame.
    seed : int
        Seed of the fixed pattern.
    """

    shape: tuple[int, int]
    gain: float = 1.5
    bias: float = 1000.0
    read_noise: float = 8.0
    full_well: float = 65535.0
    hot_pixels: int = 0
    hot_columns: int = 0
    banding: float = 0.0
    seed: int = 0
    dtype: type = np.uint16
    pattern: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        rng = np.random.default_rng(self.seed)
        height, width = self.shape
        pattern = np.zeros(self.shape)
        pattern += rng.normal(0.0, self.banding, (height, 1)) if self.banding else 0.0
        columns = rng.integers(0, width, self.hot_columns)
        pattern[:, columns] += rng.uniform(200.0, 3000.0, self.hot_columns)
        rows, cols = (
            rng.integers(0, height, self.hot_pixels),
            rng.integers(0, width, self.hot_pixels),
        )
        pattern[rows, cols] += rng.uniform(500.0, 30000.0, self.hot_pixels)
        object.__setattr__(self, "pattern", pattern)


def star_electrons(shape: tuple[int, int], stars: Stars, psf: PSF) -> np.ndarray:
    """The stars alone, in electrons: no sky, no noise, no detector (float64)."""
    image = np.zeros(shape)
    _add_stars(image, stars, psf)
    return image


def _add_stars(image: np.ndarray, stars: Stars, psf: PSF) -> None:
    """Add the electrons of every star to ``image`` (in place)."""
    height, width = image.shape
    half = int(np.ceil(psf.radius))
    for x, y, flux in zip(stars.x, stars.y, stars.flux, strict=False):
        cx, cy = int(np.rint(x)), int(np.rint(y))
        if cx + half < 0 or cy + half < 0 or cx - half >= width or cy - half >= height:
            continue
        stamp = flux * psf.stamp(x - cx, y - cy, half)
        y0, x0 = cy - half, cx - half
        ys, xs = (
            slice(max(0, -y0), min(stamp.shape[0], height - y0)),
            slice(max(0, -x0), min(stamp.shape[1], width - x0)),
        )
        image[y0 + ys.start : y0 + ys.stop, x0 + xs.start : x0 + xs.stop] += stamp[ys, xs]


def _cosmic_rays(image: np.ndarray, n: int, rng: np.random.Generator) -> None:
    """Add ``n`` cosmic rays: single pixels and short tracks of 2 to 5 pixels."""
    height, width = image.shape
    for _ in range(n):
        length = int(rng.choice([1, 1, 2, 3, 5]))
        angle = rng.uniform(0, np.pi)
        x, y = rng.uniform(0, width), rng.uniform(0, height)
        energy = rng.uniform(2e3, 3e4)
        for step in range(length):
            col = int(x + step * np.cos(angle))
            row = int(y + step * np.sin(angle))
            if 0 <= row < height and 0 <= col < width:
                image[row, col] += energy / length


def render(
    detector: Detector,
    stars: Stars,
    psf: PSF,
    rng: np.random.Generator,
    *,
    sky: float = 200.0,
    gradient: tuple[float, float] = (0.0, 0.0),
    cosmic_rays: int = 0,
    noise: bool = True,
) -> np.ndarray:
    """Render one exposure and return it in ADU, in the detector's dtype.

    Parameters
    ----------
    detector : Detector
    stars : Stars
        Where the stars are in this frame and how bright.
    psf : PSF
    rng : numpy Generator
        Noise and cosmic rays are drawn from it.
    sky : float
        Sky in electrons per pixel at the frame centre.
    gradient : (gx, gy)
        Change of the sky in electrons per pixel, along x and along y.
    cosmic_rays : int
        Number of cosmic-ray hits.
    noise : bool
        Poisson noise on the electrons and Gaussian read noise.
    """
    height, width = detector.shape
    electrons = star_electrons(detector.shape, stars, psf)
    yy, xx = np.mgrid[0:height, 0:width]
    electrons += sky + gradient[0] * (xx - width / 2) + gradient[1] * (yy - height / 2)
    np.maximum(electrons, 0.0, out=electrons)
    if noise:
        electrons = rng.poisson(electrons).astype(np.float64)
        electrons += rng.normal(0.0, detector.read_noise, detector.shape)
    _cosmic_rays(electrons, cosmic_rays, rng)
    adu = electrons / detector.gain + detector.bias + detector.pattern
    ceiling = min(
        detector.full_well,
        np.iinfo(detector.dtype).max if np.dtype(detector.dtype).kind in "ui" else np.inf,
    )
    return np.clip(np.rint(adu), 0, ceiling).astype(detector.dtype)
