"""Robustness: fixed patterns, cosmic rays, saturation, clouds, and frames to refuse."""

from __future__ import annotations

import numpy as np
import pytest

from donutguide import Reason, Reference
from donutguide.sim import Detector, Gaussian, random_stars, render
from tests.helpers import rendered_pair

SHIFT = (1.37, -2.61)


def _error(measured, shift=SHIFT):
    return max(abs(measured.x - shift[0]), abs(measured.y - shift[1]))


def test_hot_columns_hot_pixels_and_banding_do_not_pin_the_shift_at_zero():
    detector = Detector((384, 384), hot_columns=6, hot_pixels=300, banding=15.0, seed=4)
    reference, frame, _ = rendered_pair(SHIFT, detector=detector, flux=(2e4, 3e5), seed=1)
    measured = Reference(reference).measure(frame)
    assert measured.ok, measured.reason
    assert measured.defects >= 250  # the hot pixels, not the hot columns
    assert _error(measured) < 0.05


def test_without_the_fixed_pattern_removal_a_hot_column_does_pin_it():
    """The failure the removal exists for (so the test above can fail), in the projections."""
    detector = Detector((384, 384), hot_columns=6, hot_pixels=300, banding=15.0, seed=4)
    reference, frame, _ = rendered_pair(SHIFT, detector=detector, flux=(2e4, 3e5), seed=1)
    naive = Reference(
        reference, fixed_pattern=False, repair_defects=False, refine="projections"
    ).measure(frame)
    assert abs(naive.x) < 0.1  # locked onto the hot columns


def test_three_hundred_cosmic_rays_move_the_shift_by_less_than_five_hundredths():
    reference, frame, _ = rendered_pair(SHIFT, shape=(512, 512), n_stars=80, seed=2)
    clean = Reference(reference).measure(frame)
    _, hit, _ = rendered_pair(
        SHIFT, shape=(512, 512), n_stars=80, seed=2, frame_kwargs={"cosmic_rays": 300}
    )
    measured = Reference(reference).measure(hit)
    assert measured.ok, measured.reason
    assert measured.defects > 200
    assert abs(measured.x - clean.x) < 0.05 and abs(measured.y - clean.y) < 0.05
    assert _error(measured) < 0.05


def test_cosmic_rays_in_the_reference_are_repaired_too():
    reference, frame, _ = rendered_pair(
        SHIFT, shape=(512, 512), n_stars=80, seed=3, reference_kwargs={"cosmic_rays": 300}
    )
    measured = Reference(reference).measure(frame)
    assert measured.ok, measured.reason
    assert _error(measured) < 0.05


def test_saturated_stars_move_the_shift_by_less_than_five_hundredths():
    detector = Detector((384, 384), full_well=20000.0)
    reference, frame, _ = rendered_pair(SHIFT, detector=detector, flux=(3e4, 1e7), seed=5)
    assert (reference == 20000).sum() > 50
    measured = Reference(reference).measure(frame)
    assert measured.ok, measured.reason
    assert _error(measured) < 0.05


@pytest.mark.parametrize("transmission", [0.3, 0.1, 0.03])
def test_thin_cloud_leaves_a_trusted_and_accurate_shift(transmission):
    reference, frame, _ = rendered_pair(
        SHIFT, shape=(512, 512), n_stars=120, flux=(1e4, 1e6), seed=6, scale=transmission
    )
    measured = Reference(reference).measure(frame)
    assert measured.ok, measured.reason
    assert abs(measured.flux_ratio - transmission) < 0.3 * transmission
    assert _error(measured) < max(4 * max(measured.sigma_x, measured.sigma_y), 0.01)


def test_thick_cloud_is_refused_not_guessed():
    reference, frame, _ = rendered_pair(
        SHIFT, shape=(256, 256), n_stars=40, flux=(2e3, 5e4), seed=7, scale=0.01
    )
    measured = Reference(reference).measure(frame)
    assert not measured.ok
    # at 1 % no star stands out of the noise: the frame is blank, not another field
    assert measured.code is Reason.BLANK, measured
    assert "the frame shows no stars" in measured.reason


def test_pure_noise_is_refused_with_a_reason():
    rng = np.random.default_rng(8)
    reference, _, _ = rendered_pair(SHIFT, seed=8)
    noise = rng.normal(1000.0, 10.0, reference.shape).astype(np.float32)
    measured = Reference(reference).measure(noise)
    assert not measured.ok
    assert measured.code is Reason.BLANK, measured  # not another field: the loop waits
    assert not measured.code.another_field
    assert "the frame shows no stars, only noise" in measured.reason
    backwards = Reference(noise).measure(reference)
    assert backwards.code is Reason.BLANK and "the reference shows no stars" in backwards.reason


def test_a_frame_without_stars_is_refused():
    detector = Detector((256, 256))
    rng = np.random.default_rng(9)
    stars = random_stars(detector.shape, 40, rng)
    reference = render(detector, stars, Gaussian(3.0), rng)
    empty = render(detector, stars.scaled(0.0), Gaussian(3.0), rng)
    measured = Reference(reference).measure(empty)
    assert not measured.ok
    assert measured.code is Reason.BLANK, measured


@pytest.mark.parametrize("seed", [10, 11, 12])
def test_another_star_field_is_refused(seed):
    detector = Detector((512, 512))
    rng = np.random.default_rng(seed)
    reference = render(detector, random_stars(detector.shape, 150, rng), Gaussian(2.5), rng)
    other = render(detector, random_stars(detector.shape, 150, rng), Gaussian(2.5), rng)
    measured = Reference(reference).measure(other)
    assert not measured.ok, measured
    assert measured.code.another_field, measured


@pytest.mark.parametrize(("size", "count"), [(512, 150), (256, 60), (200, 40)])
def test_another_sparse_field_is_never_trusted_at_any_offset(size, count):
    # with a wide search, the few brightest stars of two unrelated fields line up in
    # both projections (and in coarse strips) at some offset: the pixel-level check
    # of the brightest peaks must refuse every one
    detector = Detector((size, size))
    for seed in range(100, 112):
        rng = np.random.default_rng(seed)
        reference = render(detector, random_stars(detector.shape, count, rng), Gaussian(2.5), rng)
        other = render(detector, random_stars(detector.shape, count, rng), Gaussian(2.5), rng)
        for max_shift in (None, 50):
            measured = Reference(reference, max_shift=max_shift).measure(other)
            assert not measured.ok, (seed, max_shift, measured)


def test_seeing_change_does_not_bias_the_shift():
    detector = Detector((384, 384))
    rng = np.random.default_rng(13)
    stars = random_stars(detector.shape, 60, rng, flux=(1e4, 3e5))
    reference = render(detector, stars, Gaussian(2.0), rng)
    frame = render(detector, stars.moved(*SHIFT), Gaussian(4.5), rng)
    measured = Reference(reference).measure(frame)
    assert measured.ok, measured.reason
    assert _error(measured) < 0.03
