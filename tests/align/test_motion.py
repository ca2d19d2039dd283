"""Motions of a field as similarity transforms: apply, compose, invert, closure over frames."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from donutguide import InputError, Reference
from donutguide.align.motion import Similarity
from donutguide.io import read_frame
from donutguide.measure.shift import frame_centre
from donutguide.sim import Detector, Gaussian, random_stars, render
from donutguide.sim.field import Stars

CENTRE = frame_centre((400, 500))

angles = st.floats(-5.0, 5.0)
scales = st.floats(0.97, 1.03)
moves = st.floats(-50.0, 50.0)


def _turned(x, y, rotation, scale, centre=CENTRE):
    return Similarity(x, y, rotation, scale, centre)


def test_a_star_at_p_lands_where_the_contract_says():
    motion = _turned(3.0, -2.0, 90.0, 2.0)
    centre = np.array(CENTRE)
    star = centre + np.array([1.0, 0.0])  # one pixel along +x from the centre
    # turned 90 deg from +x toward +y and doubled: two pixels along +y, then moved
    np.testing.assert_allclose(motion.apply(star), centre + np.array([3.0, 0.0]), atol=1e-12)
    np.testing.assert_allclose(motion.apply(centre), centre + np.array([3.0, -2.0]), atol=1e-12)


def test_a_plain_shift_composes_as_a_sum_and_stays_a_shift():
    both = _turned(1.5, -0.25, 0.0, 1.0).after(_turned(-4.0, 2.0, 0.0, 1.0))
    assert both.is_shift
    assert (both.x, both.y) == (-2.5, 1.75)
    assert _turned(1.5, -0.25, 0.0, 1.0).inverse() == _turned(-1.5, 0.25, 0.0, 1.0)


@given(moves, moves, angles, scales, moves, moves, angles, scales)
def test_composing_is_applying_one_map_then_the_other(x1, y1, r1, s1, x2, y2, r2, s2):
    first, then = _turned(x1, y1, r1, s1), _turned(x2, y2, r2, s2)
    points = np.array([[0.0, 0.0], [499.0, 0.0], [0.0, 399.0], [123.4, 321.0]])
    both = then.after(first)
    np.testing.assert_allclose(both.apply(points), then.apply(first.apply(points)), atol=1e-9)
    assert math.isclose(both.rotation, r1 + r2, abs_tol=1e-9)
    assert math.isclose(both.scale, s1 * s2, rel_tol=1e-12)


@given(moves, moves, angles, scales)
def test_the_inverse_undoes_the_motion(x, y, rotation, scale):
    motion = _turned(x, y, rotation, scale)
    points = np.array([[10.0, 20.0], [480.0, 390.0]])
    np.testing.assert_allclose(motion.inverse().apply(motion.apply(points)), points, atol=1e-9)
    identity = motion.inverse().after(motion)
    assert math.isclose(identity.x, 0.0, abs_tol=1e-9) and math.isclose(identity.y, 0, abs_tol=1e-9)
    assert math.isclose(identity.rotation, 0.0, abs_tol=1e-9)
    # not the negated motion once a moved field turns (off by about |t|·angle)
    if abs(rotation) > 0.5 and math.hypot(x, y) > 5:
        negated = _turned(-x, -y, -rotation, 1 / scale)
        assert np.abs(negated.apply(motion.apply(points)) - points).max() > 0.01


@given(moves, moves, angles, scales, st.floats(-300, 300), st.floats(-300, 300))
def test_moving_the_centre_keeps_the_map_and_gives_that_pixels_motion(x, y, r, s, cx, cy):
    motion = _turned(x, y, r, s)
    there = motion.about((cx, cy))
    points = np.array([[0.0, 0.0], [250.0, 100.0]])
    np.testing.assert_allclose(there.apply(points), motion.apply(points), atol=1e-9)
    np.testing.assert_allclose((there.x, there.y), motion.apply((cx, cy)) - (cx, cy), atol=1e-9)


def test_a_motion_that_cannot_be_a_map_is_refused_with_its_values():
    with pytest.raises(InputError, match=r"scale > 0.*scale=0\.0"):
        Similarity(0.0, 0.0, 0.0, 0.0)
    with pytest.raises(InputError, match="x=nan"):
        Similarity(math.nan, 0.0)


def _three_frames():
    """A rendered field at three times: each frame turned and moved from the one before."""
    shape = (512, 512)
    detector = Detector(shape)
    rng = np.random.default_rng(11)
    stars = random_stars(shape, 400, rng, flux=(5e3, 2e5), margin=-60.0)
    truths = [
        Similarity(0.0, 0.0, centre=frame_centre(shape)),
        Similarity(24.3, -18.1, 0.4, 1.002, frame_centre(shape)),
        Similarity(-17.8, 21.6, -0.5, 0.998, frame_centre(shape)),
    ]
    frames, motion = [], truths[0]
    for step in truths:
        motion = step.after(motion)
        moved = motion.apply(np.column_stack([stars.x, stars.y]))
        seen = Stars(moved[:, 0], moved[:, 1], stars.flux)
        frames.append(render(detector, seen, Gaussian(3.0), rng, sky=300.0))
    return frames, truths


def _measured(reference, frame) -> Similarity:
    shift = Reference(reference, refine="pixels").measure(frame)
    assert shift.ok, shift.reason
    return Similarity.from_shift(shift, frame_centre(frame.shape))


def test_measured_motions_of_a_turning_field_close_over_three_frames():
    (a, b, c), truths = _three_frames()
    a_to_b, b_to_c, a_to_c = _measured(a, b), _measured(b, c), _measured(a, c)
    for measured, truth in ((a_to_b, truths[1]), (b_to_c, truths[2])):
        assert abs(measured.rotation - truth.rotation) < 0.005
        assert abs(measured.x - truth.x) < 0.02 and abs(measured.y - truth.y) < 0.02
    chained = b_to_c.after(a_to_b)
    assert abs(chained.x - a_to_c.x) < 0.02 and abs(chained.y - a_to_c.y) < 0.02
    assert abs(chained.rotation - a_to_c.rotation) < 0.005
    # the motion from b to c found from the two measured against a
    derived = a_to_c.after(a_to_b.inverse())
    assert abs(derived.x - b_to_c.x) < 0.02 and abs(derived.y - b_to_c.y) < 0.02
    # differences of shifts, the old way, are off by far more than the precision
    old = (a_to_c.x - a_to_b.x - b_to_c.x, a_to_c.y - a_to_b.y - b_to_c.y)
    assert math.hypot(*old) > 0.1


@pytest.mark.realdata
def test_the_microobservatory_night_closes_over_frames_10_60_100(real):
    """The field turns by ~0.18 deg per 50 frames: composed maps close, differences do not."""
    paths = sorted((real / "microobservatory-hatp32").glob("*.FITS.gz"))
    frames = {k: read_frame(paths[k]).data for k in (10, 60, 100)}
    first, then, whole = (
        _measured(frames[10], frames[60]),
        _measured(frames[60], frames[100]),
        _measured(frames[10], frames[100]),
    )
    assert whole.rotation < -0.3  # the field did turn
    chained = then.after(first)
    assert math.hypot(chained.x - whole.x, chained.y - whole.y) < 0.05
    assert abs(chained.rotation - whole.rotation) < 0.005
    assert math.hypot(first.x + then.x - whole.x, first.y + then.y - whole.y) > 0.2
