"""Shared pieces of the benchmarks: peers, timing, scenarios, the noise bound."""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from astropy.io import fits

from donutguide.sim import PSF, Detector, Stars, star_electrons

__all__ = [
    "Scenario",
    "cramer_rao",
    "donuts_peer",
    "skimage_peer",
    "timed",
    "write_fits",
]


@dataclass(frozen=True)
class Scenario:
    """A kind of frame pair: PSF, field, detector and what happens to the frame."""

    name: str
    psf: PSF
    n_stars: int = 150
    flux: tuple[float, float] = (3e3, 3e5)
    detector: dict = field(default_factory=dict)
    frame: dict = field(default_factory=dict)
    transmission: float = 1.0
    sky: float = 300.0


def timed(function, repeat: int = 7) -> tuple[float, object]:
    """Best wall time of ``function()`` over ``repeat`` runs (seconds), and its result."""
    best, result = float("inf"), None
    for _ in range(repeat):
        start = time.perf_counter()
        result = function()
        best = min(best, time.perf_counter() - start)
    return best, result


def write_fits(path: Path, image: np.ndarray, exposure: float = 30.0) -> Path:
    """Write ``image`` as a FITS file with an EXPTIME keyword (what peers expect)."""
    header = fits.Header()
    header["EXPTIME"] = exposure
    fits.PrimaryHDU(image, header=header).writeto(path, overwrite=True)
    return path


def cramer_rao(detector: Detector, stars: Stars, psf: PSF, sky: float) -> tuple[float, float]:
    """Photon-noise bound on the shift (x, y) between two frames of this field.

    The Fisher information of one frame is sum((d mu / d shift)^2 / variance) over
    pixels, with mu in electrons and variance mu + read noise^2; both frames are
    noisy, so the bound on the difference is sqrt(2 / information).
    """
    step = 0.01

    def mean(dx, dy):
        return star_electrons(detector.shape, stars.moved(dx, dy), psf) + sky

    centre = mean(0.0, 0.0)
    variance = centre + detector.read_noise**2
    bounds = []
    for dx, dy in ((step, 0.0), (0.0, step)):
        slope = (mean(dx, dy) - mean(-dx, -dy)) / (2 * step)
        bounds.append(float(np.sqrt(2.0 / np.sum(slope**2 / variance))))
    return bounds[0], bounds[1]


def donuts_peer():
    """The original ``donuts`` (PyPI 0.4.0) as ``measure(reference_path, frame_path)``.

    Returns None when it is not installed. Its shifts are corrections; they are
    turned into star motion here.
    """
    try:
        from donuts import Donuts
    except ImportError:
        return None

    class Peer:
        def __init__(self, reference_path):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                self.donuts = Donuts(str(reference_path), exposure="EXPTIME")

        def measure(self, frame_path):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                shift = self.donuts.measure_shift(str(frame_path))
            return -float(shift.x.value), -float(shift.y.value)

    return Peer


def skimage_peer():
    """scikit-image's upsampled phase cross-correlation (upsample 100), or None."""
    try:
        from skimage.registration import phase_cross_correlation
    except ImportError:
        return None

    def measure(reference, frame):
        shift, _, _ = phase_cross_correlation(
            reference.astype(np.float64),
            frame.astype(np.float64),
            upsample_factor=100,
            normalization=None,
        )
        return -float(shift[1]), -float(shift[0])

    return measure
