"""A simulated camera on a simulated mount: each exposure sees the pointing error.

Stars are rendered at their positions moved by the mount's pointing error at
several moments of the exposure (so they smear with periodic error), through a
camera of given plate scale and angle. Seeing and passing clouds change from
frame to frame. Image motion that is not the mount's (the atmosphere's tip-tilt,
wind gusts: `donutguide.sim.seeing`, `donutguide.sim.gusts`) is added as each
one's mean over the exposure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from donutguide.frames import Frame
from donutguide.mounts.simulated import SimulatedMount
from donutguide.sim import Detector, Gaussian, Stars, random_stars, star_electrons

__all__ = ["SimulatedCamera", "Sky"]


@dataclass(frozen=True)
class Sky:
    """Conditions: seeing (FWHM px, and its wander) and clouds (start, end, transmission)."""

    fwhm: float = 3.0
    fwhm_wander: float = 0.0
    clouds: tuple[tuple[float, float, float], ...] = ()
    sky: float = 300.0

    def transmission(self, t: float) -> float:
        for start, end, value in self.clouds:
            if start <= t < end:
                return value
        return 1.0


@dataclass
class SimulatedCamera:
    """Renders exposures of a fixed star field as the mount moves.

    Parameters
    ----------
    mount : SimulatedMount
    shape : (height, width)
    plate_scale : float
        Arcsec per pixel.
    angle : float
        Camera angle, degrees: the direction of +RA on the sky, from +x towards +y.
    parity : int
        +1 or -1 (a mirror in the optical path flips Dec).
    exposure, readout : float
        Seconds.
    substeps : int
        Moments of the exposure rendered (smearing).
    motion : tuple
        Image motion besides the mount's: objects with ``mean(start, end)`` giving
        the mean (ra, dec) offset in arcsec over an exposure.
    """

    mount: SimulatedMount
    shape: tuple[int, int] = (256, 256)
    plate_scale: float = 1.0
    angle: float = 0.0
    parity: int = 1
    exposure: float = 20.0
    readout: float = 5.0
    substeps: int = 4
    sky: Sky = field(default_factory=Sky)
    n_stars: int = 40
    seed: int = 0
    binning: int = 1
    filter_name: str = "V"
    field_name: str = "TARGET"
    motion: tuple = ()

    def __post_init__(self) -> None:
        self.rng = np.random.default_rng(self.seed)
        self.detector = Detector(self.shape, seed=self.seed)
        self.stars: Stars = random_stars(self.shape, self.n_stars, self.rng, flux=(2e4, 6e5))
        self.count = 0

    def jacobian(self) -> np.ndarray:
        """Pixels of star motion per arcsec of pointing offset (ra, dec) on the sky."""
        a = math.radians(self.angle)
        rotation = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
        flip = -1.0 if self.mount.pier_side() == "east" else 1.0
        return -flip * rotation @ np.diag([1.0, float(self.parity)]) / self.plate_scale

    def star_offset(self, t: float | np.ndarray) -> np.ndarray:
        """Where the stars are, in pixels from their nominal place, at time(s) ``t``."""
        ra, dec = self.mount.error(t)
        return self.jacobian() @ np.vstack([np.atleast_1d(ra), np.atleast_1d(dec)])

    def expose(self) -> tuple[Frame, dict]:
        """Take one exposure starting at the mount's `now`; advance time past readout.

        Returns the frame and the truth: the mean star offset over the exposure.
        """
        start = self.mount.now
        moments = start + (np.arange(self.substeps) + 0.5) * self.exposure / self.substeps
        offsets = self.star_offset(moments)
        if self.motion:
            end = start + self.exposure
            seen = np.sum([source.mean(start, end) for source in self.motion], axis=0)
            offsets = offsets + (self.jacobian() @ seen)[:, None]
        fwhm = self.sky.fwhm * (1.0 + self.sky.fwhm_wander * self.rng.standard_normal())
        psf = Gaussian(max(1.2, fwhm))
        transmission = self.sky.transmission(start)
        electrons = np.full(self.shape, self.sky.sky)
        for dx, dy in offsets.T:
            stars = self.stars.moved(dx, dy).scaled(transmission / self.substeps)
            electrons += star_electrons(self.shape, stars, psf)
        detector = self.detector
        electrons = self.rng.poisson(electrons) + self.rng.normal(
            0.0, detector.read_noise, self.shape
        )
        adu = electrons / detector.gain + detector.bias + detector.pattern
        adu = np.clip(np.rint(adu), 0, min(detector.full_well, 65535))
        header = {
            "EXPTIME": self.exposure,
            "FILTER": self.filter_name,
            "OBJECT": self.field_name,
            "XBINNING": self.binning,
            "PIERSIDE": self.mount.pier_side().upper(),
            "DATE-OBS": start,
            "IMAGETYP": "LIGHT",
        }
        self.count += 1
        frame = Frame(data=adu.astype(np.uint16), header=header, path=f"sim-{self.count:05d}")
        self.mount.now = start + self.exposure + self.readout
        truth = {"start": start, "x": float(offsets[0].mean()), "y": float(offsets[1].mean())}
        return frame, truth
