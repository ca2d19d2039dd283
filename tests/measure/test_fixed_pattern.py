"""A faint field on an uncalibrated detector: the detector's own pattern is not the stars.

The frames are rendered with known truth: a faint, loose cluster (a few hundred
stars of 150 to 3000 e-, FWHM 3.5 px, sky 300 e-) whose projections hold too little
starlight for a clear peak, on a detector whose fixed pattern (warm pixels in every
pixel, hot pixels, row banding) is the same in every frame and, pixel for pixel,
stronger than the faint stars. Uncorrected, that pattern correlates at zero lag
far above the stars and pins the 2-D match at 0.
"""

from __future__ import annotations

import numpy as np
import pytest

from donutguide import measure_shift
from donutguide.measure.clean.detector import detector_spike
from donutguide.sim import Detector, Gaussian, Stars, render

SHAPE = (640, 768)
WARM = 12.0  # ADU: mean of the warm pixels' exponential dark signal


def _cluster(rng, n: int = 400) -> Stars:
    height, width = SHAPE
    return Stars(
        rng.normal(width / 2, width / 8, n),
        rng.normal(height / 2, height / 8, n),
        np.exp(rng.uniform(np.log(150.0), np.log(3000.0), n)),
    )


def _detector(seed: int) -> tuple[Detector, np.ndarray]:
    """A detector with hot pixels and banding, and its warm pixels (the same every frame)."""
    detector = Detector(SHAPE, read_noise=10.0, hot_pixels=300, banding=5.0, seed=seed)
    return detector, np.random.default_rng(seed + 1).exponential(WARM, SHAPE)


def _exposure(detector, warm, stars, rng) -> np.ndarray:
    return render(detector, stars, Gaussian(3.5), rng, sky=300.0).astype(float) + warm


def _pair(rng, shift, seed: int = 3) -> tuple[np.ndarray, np.ndarray]:
    detector, warm = _detector(seed)
    stars = _cluster(rng)
    return _exposure(detector, warm, stars, rng), _exposure(
        detector, warm, stars.moved(*shift), rng
    )


def _assert_found(measured, shift) -> None:
    """Trusted, within 0.3 px of the true motion and within 4 sigma of it on each axis."""
    assert measured.ok, measured.reason
    error = (measured.x - shift[0], measured.y - shift[1])
    assert max(map(abs, error)) < 0.3, (measured, shift)
    assert abs(error[0]) < 4 * measured.sigma_x and abs(error[1]) < 4 * measured.sigma_y


@pytest.mark.parametrize("shift", [(-14.2, 3.6), (-3.3, 1.7), (9.8, -17.4)])
def test_the_2d_match_finds_a_faint_field_on_a_fixed_pattern(shift):
    """The projections alone refuse these frames or measure them only roughly; the 2-D
    match measures them."""
    rng = np.random.default_rng(int(100 * abs(shift[0])))
    reference, frame = _pair(rng, shift)
    measured = measure_shift(reference, frame, refine="projections")
    _assert_found(measured, shift)
    # with the 2-D match asked to be far more distinct, the stars matched one to one
    # (or the projections, as no better than 0.15 px) answer: when trusted, honestly
    strict = measure_shift(reference, frame, refine="projections", min_distinct=1e6)
    if strict.ok:
        assert abs(strict.x - shift[0]) < 3 * strict.sigma_x, strict
        assert abs(strict.y - shift[1]) < 3 * strict.sigma_y, strict


@pytest.mark.parametrize("shift", [(-14.2, 3.6), (9.8, -17.4)])
def test_a_faint_field_on_a_fixed_pattern_is_trusted_at_its_true_motion(shift):
    rng = np.random.default_rng(int(100 * abs(shift[0])))
    measured = measure_shift(*_pair(rng, shift))
    _assert_found(measured, shift)


def test_a_small_motion_is_not_pulled_toward_zero_by_the_pattern():
    """A pattern both frames share pulls a fit of their pixels toward no motion.

    Where the projections alone find such a frame too faint, the 2-D match, which
    takes the pattern out, measures it instead of the pixels' fit.
    """
    rng = np.random.default_rng(7)
    for _ in range(6):
        shift = rng.uniform(-5, 5, 2)
        measured = measure_shift(*_pair(rng, shift))
        _assert_found(measured, shift)


def test_a_faint_field_that_did_not_move_is_trusted_at_zero():
    """Removing the detector's spike keeps the stars' own peak at zero lag."""
    rng = np.random.default_rng(17)
    for _ in range(3):
        reference, frame = _pair(rng, (0.0, 0.0))
        measured = measure_shift(reference, frame)
        assert measured.ok, measured.reason
        assert abs(measured.x) < 0.15 and abs(measured.y) < 0.15, measured


def test_another_faint_field_on_the_same_detector_is_not_trusted_at_zero():
    """The two frames share only the detector's pattern: nothing may be trusted."""
    rng = np.random.default_rng(23)
    detector, warm = _detector(3)
    for _ in range(4):
        reference = _exposure(detector, warm, _cluster(rng), rng)
        frame = _exposure(detector, warm, _cluster(rng), rng)
        measured = measure_shift(reference, frame)
        assert not measured.ok, measured


def test_the_uncertainty_of_a_faint_field_is_true():
    """Over fresh noise and fields, RMS error / reported sigma lies between 0.5 and 2.

    A field whose strips line up too weakly may be refused (the judge's strip check,
    not the 2-D match): at most one in five.
    """
    rng = np.random.default_rng(5)
    ratios, refused = [], []
    for _ in range(12):
        shift = rng.uniform(-20, 20, 2)
        measured = measure_shift(*_pair(rng, shift))
        if not measured.ok:
            refused.append(measured.code)
            continue
        error = (measured.x - shift[0], measured.y - shift[1])
        ratios.append((error[0] / measured.sigma_x, error[1] / measured.sigma_y))
    assert len(refused) <= 2, refused
    rms = np.sqrt(np.mean(np.square(ratios), axis=0))
    assert np.all((rms > 0.5) & (rms < 2.0)), rms


def test_the_detector_spike_is_the_fixed_pattern_and_never_a_star():
    rng = np.random.default_rng(2)
    pattern = rng.normal(0.0, 10.0, (300, 300))
    first, second = (pattern + rng.normal(0.0, 20.0, pattern.shape) for _ in range(2))
    assert detector_spike(first, second) == pytest.approx(np.sum(pattern**2), rel=0.05)
    # frames with nothing in common: their correlation's steps are noise
    assert detector_spike(*(rng.normal(0.0, 20.0, pattern.shape) for _ in range(2))) == 0.0
    # under-sampled stars that did not move, with fresh noise: a smooth peak, no spike
    detector = Detector((300, 300), read_noise=10.0)
    stars = Stars(rng.uniform(0, 300, 200), rng.uniform(0, 300, 200), np.full(200, 3e4))
    frames = [render(detector, stars, Gaussian(1.5), rng, sky=100.0).astype(float) for _ in "ab"]
    first, second = (frame - np.median(frame) for frame in frames)
    assert detector_spike(first, second) == 0.0
