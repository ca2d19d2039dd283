"""Synthetic skies with known truth: PSFs, star fields, detectors."""

from donutguide.sim.field import Detector, Stars, random_stars, render, star_electrons
from donutguide.sim.psf import PSF, Donut, Gaussian, Moffat

__all__ = [
    "PSF",
    "Detector",
    "Donut",
    "Gaussian",
    "Moffat",
    "Stars",
    "random_stars",
    "render",
    "star_electrons",
]
