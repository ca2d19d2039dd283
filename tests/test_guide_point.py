"""The motion is reported at the whole frame's pixels, whatever part of it is measured."""

from __future__ import annotations

import math

import numpy as np
import pytest

from donutguide import InputError, Reference
from donutguide.sim import Detector, Gaussian, Stars, render

SHAPE = (384, 448)
TURN, MOTION = 0.5, (2.0, -1.5)  # degrees about the whole frame's centre, and px there


def _turned(x, y):
    cx, cy = 0.5 * (SHAPE[1] - 1), 0.5 * (SHAPE[0] - 1)
    angle = math.radians(TURN)
    u, v = np.asarray(x, dtype=float) - cx, np.asarray(y, dtype=float) - cy
    return (
        cx + MOTION[0] + u * math.cos(angle) - v * math.sin(angle),
        cy + MOTION[1] + u * math.sin(angle) + v * math.cos(angle),
    )


@pytest.fixture(scope="module")
def pair():
    rng = np.random.default_rng(11)
    detector = Detector(SHAPE, read_noise=10.0, seed=2)
    n = 180
    stars = Stars(
        rng.uniform(-20, SHAPE[1] + 20, n),
        rng.uniform(-20, SHAPE[0] + 20, n),
        np.exp(rng.uniform(np.log(1e4), np.log(3e5), n)),
    )
    moved = Stars(*_turned(stars.x, stars.y), stars.flux)
    reference = render(detector, stars, Gaussian(3.0), rng, sky=1000.0)
    return reference, render(detector, moved, Gaussian(3.0), rng, sky=1000.0)


@pytest.mark.parametrize("cut", [{}, {"border": 40}, {"region": (20, 300, 60, 448)}])
def test_the_motion_is_that_of_the_whole_frames_centre_or_guide_point(pair, cut):
    reference, frame = pair
    centre = (0.5 * (SHAPE[1] - 1), 0.5 * (SHAPE[0] - 1))
    for point in (None, (400.0, 60.0)):
        measured = Reference(reference, refine="pixels", guide_point=point, **cut).measure(frame)
        assert measured.ok, measured.reason
        at = centre if point is None else point
        expected = np.subtract(_turned(*at), at)
        assert abs(measured.rotation - TURN) < 0.01, measured
        assert abs(measured.x - expected[0]) < 0.03 and abs(measured.y - expected[1]) < 0.03, (
            cut,
            point,
            measured,
            expected,
        )


@pytest.mark.parametrize("point", ["12", (1.0,), (1.0, math.nan), "a pixel"])
def test_a_guide_point_that_is_not_a_pixel_is_refused(pair, point):
    with pytest.raises(InputError, match="guide_point"):
        Reference(pair[0], guide_point=point)
