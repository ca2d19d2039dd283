"""Sparse faint fields (narrow-band frames): a few tens of stars near the noise."""

from __future__ import annotations

import numpy as np

from donutguide import Reason, Reference
from donutguide.measure import MeasureOptions, ProjectionReference
from donutguide.measure.judge import choices
from donutguide.sim import Detector, Gaussian, Stars, render

SHAPE = (1024, 1024)
SKY = 1000.0


def _faint_field(rng, count: int = 20) -> Stars:
    """``count`` stars of aperture SNR ~10-30 (2.7e3-8.4e3 e- on 1000 e- of sky, FWHM 3)."""
    inside = (10.0, SHAPE[0] - 10.0)
    flux = np.exp(rng.uniform(np.log(2.7e3), np.log(8.4e3), count))
    return Stars(rng.uniform(*inside, count), rng.uniform(*inside, count), flux)


def _frame(stars: Stars, rng) -> np.ndarray:
    detector = Detector(SHAPE, read_noise=10.0, seed=3)
    return render(detector, stars, Gaussian(3.0), rng, sky=SKY)


def test_a_sparse_faint_field_is_trusted_and_right_within_its_sigma():
    rng = np.random.default_rng(11)
    stars = _faint_field(rng)
    reference = Reference(_frame(stars, rng))
    pulls, errors = [], []
    for _ in range(6):
        shift = rng.uniform(-25, 25, 2)
        measured = reference.measure(_frame(stars.moved(*shift), rng))
        assert measured.ok, measured.reason
        error = np.array([measured.x - shift[0], measured.y - shift[1]])
        errors.append(np.abs(error).max())
        pulls.append(np.abs(error / [measured.sigma_x, measured.sigma_y]).max())
    # a pair's photon bound here is ~0.02 px per axis (20 stars of SNR 10-30)
    assert max(errors) < 0.1, errors
    assert max(pulls) < 4.0, pulls  # the sigma is honest


def test_a_sparse_faint_field_of_another_field_is_never_trusted():
    rng = np.random.default_rng(12)
    for _ in range(4):
        reference = Reference(_frame(_faint_field(rng), rng))
        measured = reference.measure(_frame(_faint_field(rng), rng))
        assert not measured.ok, measured
        assert measured.code is not Reason.TRUSTED


def test_only_a_sparse_faint_reference_is_matched_by_its_stars_first():
    rng = np.random.default_rng(13)
    faint = ProjectionReference(_frame(_faint_field(rng), rng), MeasureOptions())
    assert choices.stars_first(faint.peaks, faint.projections.sky.noise)
    inside = (10.0, SHAPE[0] - 10.0)
    flux = np.exp(rng.uniform(np.log(3e3), np.log(3e5), 300))
    crowded = Stars(rng.uniform(*inside, 300), rng.uniform(*inside, 300), flux)
    rich = ProjectionReference(_frame(crowded, rng), MeasureOptions())
    assert not choices.stars_first(rich.peaks, rich.projections.sky.noise)
    bright = _faint_field(rng).scaled(100.0)  # as sparse, but bright
    sparse = ProjectionReference(_frame(bright, rng), MeasureOptions())
    assert not choices.stars_first(sparse.peaks, sparse.projections.sky.noise)
