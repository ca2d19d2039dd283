"""The motion of a lone star's light, against rendered donuts whose centroid is known."""

from __future__ import annotations

import numpy as np
import pytest

from donutguide import measure_shift
from donutguide.measure.clean.projections import project
from donutguide.measure.clean.starlight import starlight
from donutguide.measure.options import MeasureOptions
from donutguide.measure.refine.light import light_motion
from donutguide.sim import Detector, Donut, Gaussian, Stars, random_stars, render, star_electrons

SHAPE = (300, 360)
DONUT = Donut(60.0, softness=1.5)
FLUX = 3e7  # e-: a bright star, as the AuxTel frames' (~1e7 ADU in the ring)
SKY = 500.0


def _frame(detector: Detector, x: float, y: float, rng, spot: float = 0.0) -> np.ndarray:
    """A donut at (x, y); ``spot`` e- more in a compact patch on its ring at +22 px in x."""
    image = render(
        detector, Stars(np.array([x]), np.array([y]), np.array([FLUX])), DONUT, rng, sky=SKY
    )
    image = image.astype(float)
    if spot:
        bright = Stars(np.array([x + 22.0]), np.array([y]), np.array([spot]))
        image += star_electrons(SHAPE, bright, Gaussian(5.0)) / detector.gain
    return image


def _measured(reference: np.ndarray, frame: np.ndarray):
    options = MeasureOptions()
    before, after = project(reference, options), project(frame, options)
    noise = (before.sky.noise, after.sky.noise)
    return light_motion(starlight(before), starlight(after), noise)


@pytest.mark.parametrize("spot", [0.0, 0.1 * FLUX])
def test_the_light_moves_as_its_centroid(spot):
    """A moved donut, and one whose ring also brightened on one side by a tenth of its
    light: the light's centroid moved by the shift plus the spot's pull (2 px in x)."""
    rng = np.random.default_rng(7)
    detector = Detector(SHAPE, read_noise=10.0, seed=3)
    shift = (3.37, -5.81)
    reference = _frame(detector, 170.2, 150.6, rng)
    frame = _frame(detector, 170.2 + shift[0], 150.6 + shift[1], rng, spot)
    light = _measured(reference, frame)
    assert light is not None
    truth_x = shift[0] + 22.0 * spot / (FLUX + spot)
    for value, sigma, truth in (
        (light.x, light.sigma_x, truth_x),
        (light.y, light.sigma_y, shift[1]),
    ):
        assert abs(value - truth) <= max(3 * sigma, 0.02), (light, truth)
        assert sigma < 0.1, light
    assert abs(light.flux_ratio - (FLUX + spot) / FLUX) < 0.05, light


def test_a_field_of_stars_is_not_measured_by_its_light():
    """Many stars, some across the edges: their light is no one patch, no answer."""
    rng = np.random.default_rng(8)
    detector = Detector(SHAPE, read_noise=10.0, seed=3)
    stars = random_stars(SHAPE, 40, rng, flux=(3e4, 3e6))
    reference = render(detector, stars, Gaussian(3.0), rng, sky=SKY)
    frame = render(detector, stars.moved(2.3, -1.4), Gaussian(3.0), rng, sky=SKY)
    assert _measured(reference, frame) is None


def test_a_donut_at_the_edge_is_not_measured_by_its_light():
    """Part of the ring beyond the frame's edge: its centroid is not the star's."""
    rng = np.random.default_rng(9)
    detector = Detector(SHAPE, read_noise=10.0, seed=3)
    reference = _frame(detector, 20.0, 150.0, rng)
    frame = _frame(detector, 26.0, 150.0, rng)
    assert _measured(reference, frame) is None


def test_a_donut_that_changed_shape_is_trusted_as_its_light_moved():
    """The whole measurement: a bright donut whose ring brightened on one side by a
    tenth of its light, where the fits that line up its edges (the projections' peak
    at +5.9 px) disagree with its light (+6.7 px): trusted, within 3 sigmas of the
    light's motion, with sigma <= 0.5 px."""
    rng = np.random.default_rng(10)
    detector = Detector(SHAPE, read_noise=10.0, seed=3)
    spot = 0.1 * FLUX
    reference = _frame(detector, 170.2, 150.6, rng)
    frame = _frame(detector, 174.9, 146.3, rng, spot)
    truth = (4.7 + 22.0 * spot / (FLUX + spot), -4.3)
    shift = measure_shift(reference, frame)
    assert shift.ok, shift.reason
    for value, sigma, expected in zip(
        (shift.x, shift.y), (shift.sigma_x, shift.sigma_y), truth, strict=True
    ):
        assert sigma <= 0.5, shift
        assert abs(value - expected) <= 3 * sigma + 0.02, (shift, truth)


@pytest.mark.parametrize("spot", [0.0, 0.1 * FLUX])
def test_one_star_s_projections_keep_an_uncertainty_that_holds(spot):
    """The projections alone on a lone donut, checked against the pixels' mean motion:
    with its shape unchanged, as precise as they say (the check widens nothing);
    brightened on one side by a tenth of its light, within 3 sigmas of its light's
    motion. (The AuxTel pair in `test_real_frames` is where the check widens.)"""
    rng = np.random.default_rng(11)
    detector = Detector(SHAPE, read_noise=10.0, seed=3)
    reference = _frame(detector, 170.2, 150.6, rng)
    frame = _frame(detector, 174.9, 146.3, rng, spot)
    truth = (4.7 + 22.0 * spot / (FLUX + spot), -4.3)
    shift = measure_shift(reference, frame, refine="projections")
    assert shift.ok, shift.reason
    for value, sigma, expected in zip(
        (shift.x, shift.y), (shift.sigma_x, shift.sigma_y), truth, strict=True
    ):
        assert abs(value - expected) <= 3 * sigma + 0.02, (shift, truth)
        if not spot:
            assert sigma < 0.05, shift
