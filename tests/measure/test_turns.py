"""Fields turned by any angle (a re-mounted camera, a meridian flip) are measured."""

from __future__ import annotations

import numpy as np
import pytest

from donutguide import Reference
from donutguide.sim import Detector, Gaussian, Stars, random_stars, render

SHAPE = (1024, 1024)
CENTRE = np.array([(SHAPE[1] - 1) / 2, (SHAPE[0] - 1) / 2])


def _turned(stars: Stars, degrees: float, shift) -> Stars:
    """The stars turned by ``degrees`` about the frame centre, then moved by ``shift``."""
    turn = np.radians(degrees)
    matrix = np.array([[np.cos(turn), -np.sin(turn)], [np.sin(turn), np.cos(turn)]])
    at = matrix @ (np.stack((stars.x, stars.y)) - CENTRE[:, None])
    at += (CENTRE + np.asarray(shift))[:, None]
    return Stars(at[0], at[1], stars.flux)


@pytest.fixture(scope="module")
def field():
    rng = np.random.default_rng(3)
    detector = Detector(SHAPE, read_noise=10.0, seed=4)
    stars = random_stars(SHAPE, 400, rng, flux=(3e3, 3e5))
    return detector, stars, Reference(render(detector, stars, Gaussian(3.0), rng, sky=1000.0))


@pytest.mark.parametrize("degrees", [1.0, 3.0, 10.0, 180.0, -45.0])
def test_a_turned_field_is_trusted_with_its_turn_and_shift(field, degrees):
    detector, stars, reference = field
    rng = np.random.default_rng(int(degrees) + 1000)
    shift = rng.uniform(-10, 10, 2)
    frame = render(detector, _turned(stars, degrees, shift), Gaussian(3.0), rng, sky=1000.0)
    measured = reference.measure(frame)
    assert measured.ok, measured.reason
    assert abs(measured.x - shift[0]) < 0.01 and abs(measured.y - shift[1]) < 0.01, measured
    assert abs((measured.rotation - degrees + 180) % 360 - 180) < 0.003, measured.rotation
    assert abs(measured.scale - 1) < 1e-4


def test_a_sparse_turned_field_of_ten_stars_is_trusted():
    rng = np.random.default_rng(5)
    detector = Detector(SHAPE, read_noise=10.0, seed=6)
    inside = (60.0, SHAPE[0] - 60.0)
    stars = Stars(rng.uniform(*inside, 10), rng.uniform(*inside, 10), np.full(10, 3e5))
    reference = Reference(render(detector, stars, Gaussian(3.0), rng, sky=1000.0))
    frame = render(detector, _turned(stars, 120.0, (4.0, -7.0)), Gaussian(3.0), rng, sky=1000.0)
    measured = reference.measure(frame)
    assert measured.ok, measured.reason
    assert abs(measured.x - 4.0) < 0.05 and abs(measured.y + 7.0) < 0.05, measured
    assert abs(measured.rotation - 120.0) < 0.02
