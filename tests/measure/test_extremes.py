"""Pixels at the ends of their type's range and options outside theirs."""

from __future__ import annotations

import numpy as np
import pytest

from donutguide import InputError, MeasureOptions, Reason, measure_shift
from donutguide.measure.coarse.correlate import AxisMatch
from donutguide.measure.judge.verdict import Evidence, judge
from tests.helpers import rendered_pair


@pytest.mark.parametrize("dtype", [np.int64, np.uint64])
def test_64_bit_pixels_at_full_range_measure_the_true_shift(dtype):
    reference, frame, _ = rendered_pair((2.3, -1.6), seed=4)
    info = np.iinfo(dtype)
    top = max(reference.max(), frame.max())
    gain = float(info.max) / 2 / top  # pixels spread over half of the range
    low = float(info.min) / 2 if info.min else float(info.max) / 4
    shift = measure_shift(
        (reference * gain + low).astype(dtype),
        (frame * gain + low).astype(dtype),
    )
    assert shift.ok, shift.reason
    assert shift.x == pytest.approx(2.3, abs=0.05)
    assert shift.y == pytest.approx(-1.6, abs=0.05)


def test_a_64_bit_frame_of_full_range_noise_is_measured_without_error():
    rng = np.random.default_rng(2)
    info = np.iinfo(np.int64)
    noise = rng.integers(info.min, info.max, (120, 150), dtype=np.int64, endpoint=True)
    shift = measure_shift(noise, np.roll(noise, 1, axis=0))
    assert isinstance(shift.ok, bool)


@pytest.mark.parametrize(
    ("options", "said"),
    [
        (
            {"max_shift": float("inf")},
            "max_shift must be a positive number of pixels or None, got inf",
        ),
        ({"max_shift": "3"}, "max_shift must be a positive number of pixels or None, got '3'"),
        ({"min_similarity": "x"}, "min_similarity must be a number from 0 to 1, got 'x'"),
        ({"min_similarity": float("nan")}, "min_similarity must be a number from 0 to 1, got nan"),
        ({"min_similarity": 1.5}, "min_similarity must be a number from 0 to 1, got 1.5"),
        ({"lowpass": "x"}, "lowpass must be > 0 (cycles per pixel) or None, got 'x'"),
        (
            {"max_sigma": float("nan")},
            "max_sigma must be a positive number or inf (no limit), got nan",
        ),
        ({"min_significance": float("inf")}, "min_significance must be a positive number, got inf"),
        ({"repair_defects": "no"}, "repair_defects must be True or False, got 'no'"),
    ],
)
def test_an_option_outside_its_range_is_an_input_error(options, said):
    with pytest.raises(InputError) as caught:
        MeasureOptions(**options)
    assert str(caught.value) == said


def test_numpy_numbers_and_zero_similarity_are_accepted():
    options = MeasureOptions(max_shift=np.float32(8), min_similarity=0, max_sigma=np.int64(1))
    assert options.max_shift == 8
    assert MeasureOptions(max_sigma=np.inf).max_sigma == np.inf  # no limit on the uncertainty


def test_a_shift_beyond_max_shift_is_said_as_such():
    reference, frame, _ = rendered_pair((30.5, 2.0), seed=3)
    shift = measure_shift(reference, frame, max_shift=8)
    assert not shift.ok
    assert "the stars moved farther than max_shift" in shift.reason
    assert "could not be refined" not in shift.reason


@pytest.mark.parametrize(
    ("value", "limit", "shown"),
    [(0.499, 0.5, "0.499"), (0.1504, 0.15, "0.1504"), (0.31, 0.5, "0.31"), (0.5, 0.5, "0.50")],
)
def test_a_value_near_its_limit_is_shown_with_the_digits_that_tell_them_apart(value, limit, shown):
    from donutguide.measure.judge.verdict import shown_against as _against

    assert _against(value, limit) == shown


def test_a_refused_similarity_never_reads_as_its_limit():
    reference, frame, _ = rendered_pair((1.5, 0.5), seed=5)
    similarity = measure_shift(reference, frame).similarity
    limit = float(f"{similarity:.2f}")
    limit = limit if limit > similarity else limit + 0.01  # a limit just above, 2 decimals
    assert limit <= 1.0
    # judged on the strips alone (the stars matched one to one would vouch for it)
    axis = AxisMatch(1.5, 0.01, 50.0, 1.0)
    code, words = judge(Evidence(axis, axis, similarity), MeasureOptions(min_similarity=limit))
    assert code is Reason.NOT_ALIGNED
    said = words.split("similarity ")[1].split(",")[0]
    assert float(said) < limit, words
