"""Shared pieces of the benchmarks: peers, timing, scenarios, the noise bound."""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from astropy.io import fits

from donutguide.sim import PSF, Detector, Stars, random_stars, star_electrons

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
    log_flux: bool = False  # fluxes log-uniform over `flux` (else a power law)
    gradient: tuple[float, float] = (0.0, 0.0)
    noise: bool = True

    def stars(self, shape: tuple[int, int], rng: np.random.Generator) -> Stars:
        """Draw the field's stars, some beyond the edges as on the sky."""
        if not self.log_flux:
            return random_stars(shape, self.n_stars, rng, flux=self.flux)
        height, width = shape
        low, high = np.log(self.flux[0]), np.log(self.flux[1])
        return Stars(
            rng.uniform(-20, width + 19, self.n_stars),
            rng.uniform(-20, height + 19, self.n_stars),
            np.exp(rng.uniform(low, high, self.n_stars)),
        )


def timed(function, repeat: int = 7) -> tuple[float, object]:
    """Best wall time of ``function()`` over ``repeat`` runs (seconds), and its result."""
    best, result = float("inf"), None
    for _ in range(repeat):
        start = time.perf_counter()
        result = function()
        best = min(best, time.perf_counter() - start)
    return best, result


_EVICT = 64 << 20  # bytes: twice the largest last-level cache of the machines measured on


def paired(function, unit, repeat: int = 15, cold: bool = False) -> tuple[float, float, float]:
    """``function`` timed against ``unit`` in turns: the best wall time of each (seconds)
    and the median ratio of the turns. On a machine whose speed drifts (other programs,
    other guests) each ratio is of two runs made under the same load.

    Each run timed finds the caches as the one before left them for itself (``cold``
    False: run once more just before), or emptied of both (``cold``: as a new frame
    from a camera or a file finds them, a large buffer read just before), never filled
    by the other.
    """
    evict = np.ones(_EVICT // 8) if cold else None
    ours, theirs, ratios = [], [], []
    for _ in range(repeat):
        for times, run in ((theirs, unit), (ours, function)):
            if cold:
                evict.sum()
            else:
                run()
            start = time.perf_counter()
            run()
            times.append(time.perf_counter() - start)
        ratios.append(ours[-1] / theirs[-1])
    return min(ours), min(theirs), float(np.median(ratios))


def write_fits(path: Path, image: np.ndarray, exposure: float = 30.0) -> Path:
    """Write ``image`` as a FITS file with an EXPTIME keyword (what peers expect)."""
    header = fits.Header()
    header["EXPTIME"] = exposure
    fits.PrimaryHDU(image, header=header).writeto(path, overwrite=True)
    return path


def cramer_rao(
    detector: Detector, stars: Stars, psf: PSF, sky: float, reference_stars: Stars | None = None
) -> tuple[float, float]:
    """Photon-noise bound on the shift (x, y) between two noisy frames of this field.

    The Fisher information of one frame is sum((d mu / d shift)^2 / variance) over
    its pixels, with mu in electrons (the noise-free model) and variance mu + read
    noise^2. Both frames are noisy: the bound on the difference is
    sqrt(1 / I_frame + 1 / I_reference) (``reference_stars``: the reference's, when
    its stars are brighter, as through cloud).
    """
    step = 0.01

    def information(field: Stars) -> np.ndarray:
        def mean(dx, dy):
            return star_electrons(detector.shape, field.moved(dx, dy), psf) + sky

        variance = mean(0.0, 0.0) + detector.read_noise**2
        values = []
        for dx, dy in ((step, 0.0), (0.0, step)):
            slope = (mean(dx, dy) - mean(-dx, -dy)) / (2 * step)
            values.append(np.sum(slope**2 / variance))
        return np.array(values)

    frame = information(stars)
    reference = frame if reference_stars is None else information(reference_stars)
    bound = np.sqrt(1.0 / frame + 1.0 / reference)
    return float(bound[0]), float(bound[1])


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
