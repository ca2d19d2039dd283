"""The guide star's StarMass, SNR and HFD against rendered stars of known light and size."""

from __future__ import annotations

import numpy as np
import pytest

from donutguide.guide.guide_star import guide_star, measure_star
from donutguide.measure.shift import Shift
from donutguide.sim import Gaussian, Stars, star_electrons

SKY, NOISE = 500.0, 10.0


def _frame(x: float, y: float, flux: float, fwhm: float, seed: int = 0) -> np.ndarray:
    stars = Stars(np.array([x]), np.array([y]), np.array([flux]))
    light = star_electrons((128, 128), stars, Gaussian(fwhm))
    return SKY + light + np.random.default_rng(seed).normal(0.0, NOISE, light.shape)


@pytest.mark.parametrize("fwhm", [2.5, 4.0, 8.0])
def test_a_bright_star_s_light_and_half_flux_diameter_are_the_rendered_ones(fwhm):
    star = measure_star(_frame(60.3, 70.6, 2e6, fwhm), (60.0, 71.0))
    assert star.mass == pytest.approx(2e6, rel=0.02)
    # a Gaussian's half-flux diameter is its FWHM (pixels widen the smallest a little)
    assert star.hfd == pytest.approx(fwhm, rel=0.15)
    pixels = np.pi * (1.5 * fwhm) ** 2  # about the pixels above 3 sigma
    assert star.snr == pytest.approx(2e6 / (NOISE * np.sqrt(pixels)), rel=0.6)


def test_the_star_is_looked_for_where_the_shift_moved_it_and_sky_alone_is_no_star():
    frame = _frame(90.0, 40.0, 5e5, 3.0)
    moved = guide_star(frame, ((80.0, 45.0),), Shift(10.0, -5.0))
    assert moved is not None and moved.mass == pytest.approx(5e5, rel=0.05)
    assert measure_star(frame, (20.0, 100.0)) is None  # only sky in the box
    assert guide_star(frame, (), Shift(0.0, 0.0)) is None  # a reference with no star
    assert measure_star(frame, (float("nan"), 3.0)) is None
    brighter = measure_star(_frame(64.0, 64.0, 4e6, 3.0), (64.0, 64.0))
    fainter = measure_star(_frame(64.0, 64.0, 4e5, 3.0), (64.0, 64.0))
    assert brighter.snr > 5 * fainter.snr
