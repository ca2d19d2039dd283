"""The engine's one-dimensional helpers, against profiles rendered at known shifts."""

from __future__ import annotations

import numpy as np
import pytest

from donutguide.measure import profile_shift, shift_image


def _profile(centre: float, length: int = 64) -> np.ndarray:
    x = np.arange(length)
    return np.exp(-0.5 * ((x - centre) / 2.5) ** 2)


@pytest.mark.parametrize("shift", [-7.3, -0.4, 0.0, 2.5, 9.8])
def test_a_profile_rendered_at_a_known_shift_is_found(shift):
    whole, sub = profile_shift(_profile(30.0), _profile(30.0 + shift), max_shift=15)
    assert abs(whole - shift) <= 0.5
    assert sub == pytest.approx(shift, abs=0.05)  # one axis, no taper: a few hundredths


def test_a_band_limited_move_of_an_image_moves_its_star():
    y, x = np.mgrid[0:48, 0:64]
    star = np.exp(-0.5 * (((x - 30.0) / 2.5) ** 2 + ((y - 20.0) / 2.5) ** 2))
    moved = shift_image(star, 3.25, -1.5)
    expected = np.exp(-0.5 * (((x - 33.25) / 2.5) ** 2 + ((y - 18.5) / 2.5) ** 2))
    np.testing.assert_allclose(moved, expected, atol=2e-3)
