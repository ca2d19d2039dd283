"""The background along each axis: the detector's pattern, not a crowded field's stars."""

from __future__ import annotations

import numpy as np

from donutguide.measure.clean.background import axis_background
from donutguide.measure.clean.projections import project
from donutguide.measure.options import MeasureOptions
from donutguide.sim import Detector, Gaussian, Stars, render


def _crowded(detector: Detector, rng) -> np.ndarray:
    height, width = detector.shape
    n = int(1.4e-3 * height * width)  # the benchmark's 1500 stars on 1024x1024
    stars = Stars(
        rng.uniform(-20, width + 19, n),
        rng.uniform(-20, height + 19, n),
        np.exp(rng.uniform(np.log(3e3), np.log(3e5), n)),
    )
    return render(detector, stars, Gaussian(9.0), rng, sky=1000.0)


def test_a_crowded_fields_stars_are_not_taken_for_the_detectors_pattern():
    """Every strip of a crowded field holds stars: its quartiles hold their light.

    Taken out as a fixed pattern, that light (which moves with the stars) pulled the
    pixels' fit by 0.003 px. The odd and the even strips do not see it alike; the
    shared levels leave it in, and the projections' levels still take it out.
    """
    rng = np.random.default_rng(5)
    reduced = project(
        _crowded(Detector((1024, 1024), read_noise=10.0, seed=1), rng), MeasureOptions()
    )
    shared_x, shared_y = reduced.shared_levels
    axes = (
        (reduced.level_x, shared_x, reduced.strips_x, reduced.strip_height),
        (reduced.level_y, shared_y, reduced.strips_y, reduced.block_width),
    )
    for level, shared, strips, length in axes:
        raw = strips + level * length  # the strips as measured
        smooth = axis_background(raw, length, reduced.sky.noise, fixed_pattern=False)
        sharp, kept = np.std(level - smooth), np.std(shared - smooth)
        assert sharp > 3.0 and kept < 0.5 * sharp, (sharp, kept)


def test_banding_is_the_detectors_and_stays_in_the_shared_levels():
    """Bias banding runs the whole length of each row: both halves of the strips see it."""
    rng = np.random.default_rng(6)
    detector = Detector((512, 512), read_noise=10.0, banding=15.0, hot_columns=4, seed=2)
    stars = Stars(rng.uniform(0, 512, 40), rng.uniform(0, 512, 40), np.full(40, 3e4))
    reduced = project(render(detector, stars, Gaussian(3.0), rng, sky=1000.0), MeasureOptions())
    shared_x, shared_y = reduced.shared_levels
    assert np.allclose(shared_y, reduced.level_y)  # the rows' banding, all of it
    hot = np.argsort(reduced.level_x)[-4:]  # the hot columns
    assert np.allclose(shared_x[hot], reduced.level_x[hot])
