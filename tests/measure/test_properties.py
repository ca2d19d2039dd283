"""Properties that hold for any signal (hypothesis)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from donutguide import measure_shift
from donutguide.measure.coarse.correlate import AxisReference
from donutguide.measure.coarse.subpixel import fourier_shift, parabola_peak


def _profile(seed: int, length: int) -> np.ndarray:
    """A projection-like signal: a few smooth bumps on zero, away from the ends."""
    rng = np.random.default_rng(seed)
    x = np.arange(length)
    signal = np.zeros(length)
    for centre, width, height in zip(
        rng.uniform(0.3 * length, 0.7 * length, 6),
        rng.uniform(1.5, 6, 6),
        rng.uniform(1, 10, 6),
        strict=True,
    ):
        signal += height * np.exp(-0.5 * ((x - centre) / width) ** 2)
    return signal


def _image(seed: int, shift: tuple[float, float] = (0.0, 0.0), noise: int = 0) -> np.ndarray:
    """A separable, band-limited star field moved by ``shift`` (Fourier) with sky noise."""
    px = fourier_shift(_profile(seed, 160), shift[0])
    py = fourier_shift(_profile(seed + 1, 150), shift[1])
    sky = np.random.default_rng(noise).normal(100.0, 0.5, (150, 160))
    return sky + 10.0 * np.outer(py, px)


@settings(max_examples=30, deadline=None, derandomize=True)
@given(seed=st.integers(0, 10_000), roll=st.integers(-40, 40))
def test_a_rolled_projection_returns_its_roll(seed, roll):
    """With empty ends, rolling is a shift; the integer lag must come back exactly."""
    reference = _profile(seed, 256)
    axis = AxisReference(reference, 1e-3, None, "fourier", 0.2)
    found = axis.correlate(np.roll(reference, roll), 1e-3)
    assert found.candidates[0] == roll


@settings(max_examples=25, deadline=None, derandomize=True)
@given(
    seed=st.integers(0, 10_000),
    dx=st.floats(-15, 15, allow_nan=False),
    dy=st.floats(-15, 15, allow_nan=False),
)
def test_a_band_limited_shift_is_recovered(seed, dx, dy):
    # a separable image is a lattice of stars, every column crossing them all: that
    # is no sky for the fixed-pattern estimate, so only the estimator is tested here
    shift = measure_shift(_image(seed), _image(seed, (dx, dy), 1), fixed_pattern=False)
    assert abs(shift.x - dx) < 5 * shift.sigma_x + 2e-3
    assert abs(shift.y - dy) < 5 * shift.sigma_y + 2e-3


@given(left=st.floats(0, 1), right=st.floats(0, 1), centre=st.floats(1.0001, 2))
def test_the_parabola_vertex_stays_within_half_a_sample(left, centre, right):
    assert -0.5 <= parabola_peak(left, centre, right) <= 0.5
