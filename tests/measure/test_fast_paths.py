"""The shortcuts taken for speed give what the plain numpy versions give."""

from __future__ import annotations

from functools import partial

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from donutguide.measure.clean.defects import find_defects, screen_candidates
from donutguide.measure.clean.sky import _least_squares, _samples, fit_sky
from donutguide.measure.clean.sums import pixel_sums
from donutguide.measure.coarse.correlate import frequencies
from donutguide.measure.coarse.subpixel import FourierSeries
from donutguide.measure.judge.agreement import strip_agreement
from donutguide.measure.statistics import median, robust_spread, row_medians
from donutguide.sim import Detector, Gaussian, random_stars, render

DTYPES = [np.uint16, np.int16, np.uint8, np.int32, np.float32, np.float64]


def series_derivatives(
    spectrum: np.ndarray, omega: np.ndarray, weight: np.ndarray, lag: float
) -> tuple[float, float, float]:
    """Value, first and second derivative of a real Fourier series at ``lag``.

    The series is ``c(s) = sum(weight * Re(spectrum * exp(1j * omega * s)))``:
    the inverse real FFT of ``spectrum`` up to a constant factor.
    """
    phase = spectrum * np.exp(1j * omega * lag)
    value = float(np.dot(weight, phase.real))
    slope = -float(np.dot(weight * omega, phase.imag))
    curvature = -float(np.dot(weight * omega**2, phase.real))
    return value, slope, curvature


def _pixels(dtype, shape, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    if np.dtype(dtype).kind == "f":
        return rng.normal(1000.0, 30.0, shape).astype(dtype)
    info = np.iinfo(dtype)
    return rng.integers(info.min, info.max, shape, endpoint=True).astype(dtype)


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize(
    "shape", [(2048, 2048), (1001, 999), (513, 511), (77, 130), (10, 7), (300, 4000)]
)
def test_pixel_sums_match_plain_sums(dtype, shape):
    image = _pixels(dtype, shape, 1)[1:, 2:]  # a strided view, as a window gives
    threshold = float(np.quantile(image[::7, ::7], 0.99))
    sums = pixel_sums(image, n_strips=16, n_blocks=16, threshold=threshold)
    exact = image.astype(np.float64)
    height, width = image.shape
    strip, block = sums.strip_height, sums.block_width
    n_strips, n_blocks = sums.strips.shape[0], sums.blocks.shape[1]
    strips = exact[: n_strips * strip].reshape(n_strips, strip, width).sum(axis=1)
    blocks = exact[:, : n_blocks * block].reshape(height, n_blocks, block).sum(axis=2)
    rtol = 1e-6 if np.dtype(dtype) == np.float32 else 1e-12
    np.testing.assert_allclose(sums.strips, strips, rtol=rtol)
    np.testing.assert_allclose(sums.blocks, blocks, rtol=rtol)
    np.testing.assert_allclose(sums.columns, exact.sum(axis=0), rtol=rtol)
    np.testing.assert_allclose(sums.rows, exact.sum(axis=1), rtol=rtol)
    np.testing.assert_array_equal(sums.candidates, np.flatnonzero(image > threshold))
    if np.dtype(dtype).itemsize <= 2 and np.dtype(dtype).kind in "ui":
        # small integers: the float32 shortcut must be exact, not just close
        np.testing.assert_array_equal(sums.strips, strips)
        np.testing.assert_array_equal(sums.blocks, blocks)


def test_pixel_sums_without_threshold_or_bright_pixels():
    image = np.full((1100, 1000), 7, dtype=np.uint16)
    assert pixel_sums(image, n_strips=16, n_blocks=16, threshold=None).candidates.size == 0
    assert pixel_sums(image, n_strips=16, n_blocks=16, threshold=7.0).candidates.size == 0
    image[3, 5] = image[-1, -1] = 9
    found = pixel_sums(image, n_strips=16, n_blocks=16, threshold=7.5).candidates
    np.testing.assert_array_equal(found, [3 * 1000 + 5, image.size - 1])


@settings(max_examples=40, deadline=None, derandomize=True)
@given(n=st.integers(1, 300), seed=st.integers(0, 1000), nan=st.booleans())
def test_medians_are_numpys(n, seed, nan):
    values = np.random.default_rng(seed).normal(size=n).round(1)  # rounded: ties
    if nan:
        values[n // 2] = np.nan
    expected = np.median(values)
    assert median(values) == expected or (np.isnan(expected) and np.isnan(median(values)))
    rows = values[: (n // 4) * 4].reshape(-1, 4) if n >= 4 else values.reshape(1, -1)
    np.testing.assert_array_equal(row_medians(rows), np.median(rows, axis=1))
    if not nan:
        spread = 1.4826 * np.median(np.abs(values - np.median(values)))
        assert robust_spread(values) == spread


@pytest.mark.parametrize("size", [2, 8, 100, 1000, 4096, 4097])
def test_fourier_series_matches_the_direct_sum(size):
    rng = np.random.default_rng(size)
    omega, weight, _ = frequencies(size, 0.2)
    spectrum = np.fft.rfft(rng.normal(size=size))
    series = FourierSeries(spectrum, omega, weight)
    for lag in (0.0, 0.37, -3.2, 41.75):
        direct = np.array(series_derivatives(spectrum, omega, weight, lag))
        scale = np.abs(spectrum).sum() * (1 + np.abs(omega).max() ** 2)
        np.testing.assert_allclose(series.at(lag), direct, rtol=1e-12, atol=1e-13 * scale)


def _plain_strip_agreement(reference, frame, along, across, strip, noise):
    """strip_agreement written out strip by strip and column by column, as slowly as plainly."""
    n_strips, n = reference.shape
    step = int(np.rint(along))
    columns = [c for c in range(n) if 0 <= c + step < n]
    pairs, weights = [], []
    for k in range(n_strips):
        where = k + across / strip  # the frame strip that holds reference strip k
        if not 0 <= where <= n_strips - 1:
            continue
        below = int(np.floor(where))
        above = min(below + 1, n_strips - 1)
        f = where - below
        for c in columns:
            moved = (1 - f) * frame[below, c + step] + f * frame[above, c + step]
            pairs.append((reference[k, c], moved))
        weights.append((1 - f) ** 2 + f**2)
    if len(weights) < 2 or len(columns) < 4:
        return float("nan")
    a, b = np.array(pairs).T
    a, b = a - a.mean(), b - b.mean()
    signal_a = a @ a - a.size * noise[0] ** 2
    signal_b = b @ b - b.size * noise[1] ** 2 * float(np.mean(weights))
    if signal_a <= 0 or signal_b <= 0:
        return 0.0
    return float(min(1.0, (a @ b) / np.sqrt(signal_a * signal_b)))


@pytest.mark.parametrize(
    ("along", "across"), [(3.0, 0.0), (2.6, -1.7), (2.6, 130.0), (-40.2, -300.0), (0.0, 2000.0)]
)
def test_strip_agreement_matches_the_plain_version(along, across):
    rng = np.random.default_rng(3)
    reference = rng.normal(size=(16, 600)) + 20 * (rng.random((16, 600)) > 0.98)
    frame = np.roll(reference, 3, axis=1) + 0.5 * rng.normal(size=(16, 600))
    args = (along, across, 128, (1.0, 0.5))
    expected = _plain_strip_agreement(reference, frame, *args)
    found = strip_agreement(reference, frame, *args)
    assert found == pytest.approx(expected, rel=1e-10, abs=1e-12, nan_ok=True)


@pytest.mark.parametrize("shape", [(4, 100_000), (2048, 2048), (300, 90)])
def test_sky_least_squares_match_lstsq(shape):
    """The normal equations give lstsq's answer, the minimum-norm one when degenerate.

    A frame four rows high is sampled on one row: the y terms are then degenerate.
    """
    rng = np.random.default_rng(5)
    _, design = _samples(shape)
    values = design @ rng.normal(size=design.shape[1]) + 1e-3 * rng.normal(size=design.shape[0])
    expected, *_ = np.linalg.lstsq(design, values, rcond=None)
    np.testing.assert_allclose(_least_squares(design, values), expected, rtol=1e-8, atol=1e-10)


@pytest.mark.parametrize("contiguous", [True, False])
def test_defects_from_screened_bands_are_the_same(contiguous):
    """Screening the candidates band by band (as `pixel_sums` does) changes no defect."""
    shape = (2100, 1100)  # two bands
    rng = np.random.default_rng(11)
    detector = Detector(shape, hot_pixels=300, hot_columns=3, seed=4)
    image = render(detector, random_stars(shape, 200, rng), Gaussian(2.0), rng, cosmic_rays=200)
    image = image if contiguous else image[:, ::-1]
    sky = fit_sky(image)
    threshold = sky.level + 8 * sky.noise
    screen = partial(screen_candidates, sky=sky, sharpness=8.0)
    every = pixel_sums(image, n_strips=16, n_blocks=16, threshold=threshold).candidates
    kept = pixel_sums(image, n_strips=16, n_blocks=16, threshold=threshold, screen=screen)
    assert kept.candidates.size < every.size or not contiguous
    plain = find_defects(image, every, sky=sky, sharpness=8.0)
    screened = find_defects(image, kept.candidates, sky=sky, sharpness=8.0, screened=True)
    assert len(plain) > 500
    for field in ("rows", "cols", "excess"):
        np.testing.assert_array_equal(getattr(screened, field), getattr(plain, field))


@pytest.mark.parametrize("axis", [0, 1])
def test_weighted_line_sums_match_the_lines(axis):
    rng = np.random.default_rng(2)
    image = 100 + np.add.outer(np.linspace(0, 30, 300), np.linspace(0, 10, 200) ** 2 / 10)
    sky = fit_sky(image + rng.normal(0, 1, image.shape))
    lines = np.array([0, 1, 2, 150, 198])[: 4 + axis]
    weights = rng.uniform(0, 1, lines.size)
    expected = weights @ sky.line_sums(axis, lines)
    np.testing.assert_allclose(sky.weighted_line_sums(axis, lines, weights), expected, rtol=1e-12)
