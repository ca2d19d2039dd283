"""Dithering: PHD2's random offsets along the mount axes, from the original lock position."""

from __future__ import annotations

import numpy as np
import pytest

from donutguide.errors import InputError
from donutguide.guide.calibration import Calibration
from donutguide.guide.dither import LockOffset, dither_move, dither_offset


@pytest.fixture
def calibration():
    return Calibration.from_optics(
        plate_scale=1.2, angle=30.0, guide_rates=(0.5, 0.5), declination=35.0
    )


def _mount_axes(calibration, offset):
    """The offset along the RA and Dec axes, px."""
    axes = calibration.matrix / np.linalg.norm(calibration.matrix, axis=0)
    return np.linalg.solve(axes, [offset.dx, offset.dy])


def test_offsets_are_amount_times_uniform_on_each_mount_axis(calibration):
    rng = np.random.default_rng(3)
    offsets = [dither_offset(5.0, calibration, rng) for _ in range(4000)]
    along = np.array([_mount_axes(calibration, o) for o in offsets])
    assert np.abs(along).max() <= 5.0
    assert np.abs(along).max() > 4.95  # the whole range is used
    assert along.mean(axis=0) == pytest.approx([0.0, 0.0], abs=0.15)
    assert along.std(axis=0) == pytest.approx([5 / np.sqrt(3)] * 2, rel=0.05)  # uniform


def test_ra_only_keeps_dec_where_it_is(calibration):
    rng = np.random.default_rng(4)
    for _ in range(50):
        ra, dec = _mount_axes(calibration, dither_offset(3.0, calibration, rng, ra_only=True))
        assert dec == pytest.approx(0.0, abs=1e-9) and abs(ra) <= 3.0


def test_dithers_are_from_the_original_lock_so_they_never_walk_away(calibration):
    rng = np.random.default_rng(5)
    offsets = [dither_offset(5.0, calibration, rng) for _ in range(500)]
    distances = [np.hypot(o.dx, o.dy) for o in offsets]
    assert max(distances) <= 5.0 * np.sqrt(2) + 1e-9  # a random walk would reach ~110 px


def test_the_move_is_the_pulses_that_carry_the_stars_to_the_new_lock(calibration):
    old, new = LockOffset(1.0, -2.0), LockOffset(-3.0, 0.5)
    pulses = dither_move(calibration, old, new)
    moved = calibration.matrix @ pulses
    assert moved == pytest.approx([-4.0, 2.5])


def test_the_error_is_measured_from_the_moved_lock():
    assert LockOffset(2.0, -1.0).error((2.5, -1.5)) == (0.5, -0.5)


@pytest.mark.parametrize("amount", [0.0, -1.0, float("nan"), "5", True])
def test_a_bad_amount_is_refused_saying_what_was_given(calibration, amount):
    with pytest.raises(InputError, match=f"dither amount must be .*{amount!r}"):
        dither_offset(amount, calibration, np.random.default_rng(0))
