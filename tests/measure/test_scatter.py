"""The strips' answer: the reference's strips moved by the shift across, and the step."""

from __future__ import annotations

import numpy as np
import pytest

from donutguide.measure.clean.projections import project
from donutguide.measure.options import MeasureOptions
from donutguide.measure.refine.strips import _MIN_STRIPS, _line_sums, _moved_strips, on_strips
from donutguide.sim import Detector, Gaussian, random_stars, render


def _projections(shape, seed=3):
    rng = np.random.default_rng(seed)
    detector = Detector(shape, hot_pixels=300, hot_columns=2, seed=2)
    image = render(detector, random_stars(shape, 100, rng), Gaussian(3.0), rng, cosmic_rays=50)
    return project(image, MeasureOptions()), rng, detector


def _summed_anew(projections, axis, offset):
    """The moved strips summed from the pixels, repaired pixels taken out: the truth."""
    strips = projections.strips_x if axis == 0 else projections.strips_y
    strip = projections.strip_height if axis == 0 else projections.block_width
    lines = projections.pixels.shape[axis]
    first = max(0, -(-offset // strip))
    last = min(strips.shape[0], (lines + offset) // strip)
    if last - first < _MIN_STRIPS:
        return None
    level = projections.level_x if axis == 0 else projections.level_y
    starts = np.arange(first, last)[:, None] * strip
    sums = _line_sums(projections, axis, starts - offset + np.arange(strip), level)
    rows, cols, excess = projections.corrections
    line, other = (rows, cols) if axis == 0 else (cols, rows)
    index = (line + offset) // strip - first
    keep = (index >= 0) & (index < last - first)
    np.add.at(sums, (index[keep], other[keep]), -excess[keep])
    return first, sums


@pytest.mark.parametrize("shape", [(1024, 1024), (300, 200), (64, 80)])
def test_moved_strips_are_the_strips_summed_anew(shape):
    projections, _, _ = _projections(shape)
    assert projections.corrections[0].size > 0  # repaired pixels change strips too
    for axis in (0, 1):
        strip = projections.strip_height if axis == 0 else projections.block_width
        for offset in (0, 1, -1, 7, -13, strip - 1, 1 - strip, strip, -strip, strip + 3):
            got, truth = (
                _moved_strips(projections, axis, offset),
                _summed_anew(projections, axis, offset),
            )
            if truth is None:
                assert got is None
                continue
            assert got[0] == truth[0]
            np.testing.assert_allclose(got[1], truth[1], rtol=0, atol=1e-9 * np.abs(truth[1]).max())


def test_the_strips_find_a_known_shift_and_say_how_well():
    shape = (512, 512)
    _, rng, detector = _projections(shape, seed=5)
    stars = random_stars(shape, 150, rng, flux=(3e3, 1e5))
    psf = Gaussian(3.0)
    ours = project(render(detector, stars, psf, rng), MeasureOptions())
    shift = (3.37, -6.81)
    theirs = project(render(detector, stars.moved(*shift), psf, rng), MeasureOptions())
    start = (shift[0] + 0.2, shift[1] - 0.15)  # as the projections might have it
    along_x, along_y = on_strips(ours, theirs, start, MeasureOptions().lowpass)
    for answer, truth, guess in zip((along_x, along_y), shift, start, strict=True):
        assert answer is not None
        assert 0 < answer.sigma < 0.05
        assert abs(answer.shift - truth) < 5 * answer.sigma + 0.002
        assert answer.misfit(guess) > 0.1  # the guess is that far off, and it shows


def test_too_few_strips_give_no_answer():
    projections, _, _ = _projections((40, 40))
    assert on_strips(projections, projections, (0.0, 0.0), None) == (None, None)
