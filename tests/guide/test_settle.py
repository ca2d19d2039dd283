"""Settling: in range for the settle time succeeds; the timeout fails; untrusted frames drop."""

from __future__ import annotations

import math

import pytest

from donutguide.errors import InputError
from donutguide.guide.settle import Settle, SettleTracker


def _run(tracker: SettleTracker, frames):
    return [tracker.frame(t, d) for t, d in frames]


def test_settled_after_the_settle_time_in_range_one_frame_per_exposure():
    tracker = SettleTracker(Settle(pixels=1.5, time=3.0, timeout=60.0), start=100.0)
    progress = _run(tracker, [(102, 4.0), (104, 1.2), (106, 0.8), (108, 0.5)])
    assert [p.done for p in progress] == [False, False, False, True]
    assert [p.time for p in progress] == [0.0, 0.0, 2.0, 4.0]  # in range so far, as PHD2
    assert {p.settle_time for p in progress} == {3.0}  # the settle time asked for, as PHD2
    last = progress[-1]
    assert (last.status, last.total_frames, last.dropped_frames, last.elapsed) == (0, 4, 0, 8.0)


def test_a_frame_out_of_range_or_not_trusted_starts_the_settle_time_again():
    tracker = SettleTracker(Settle(pixels=1.0, time=3.0, timeout=60.0), start=0.0)
    progress = _run(tracker, [(2, 0.5), (4, 1.5), (6, 0.5), (8, None), (10, 0.2), (12, 0.3)])
    assert [p.time for p in progress] == [0.0, 0.0, 0.0, 0.0, 0.0, 2.0]
    assert not any(p.done for p in progress)
    assert progress[3].star_locked is False and math.isnan(progress[3].distance)
    assert progress[-1].dropped_frames == 1


def test_settling_fails_at_the_timeout_and_says_why():
    tracker = SettleTracker(Settle(pixels=1.0, time=5.0, timeout=10.0), start=0.0)
    progress = _run(tracker, [(4, 3.0), (8, 0.5), (12, 0.4)])
    assert [p.done for p in progress] == [False, False, True]
    assert progress[-1].status == 1 and "timed out" in progress[-1].error
    assert "1 px" in progress[-1].error


def test_a_settle_time_of_zero_settles_on_the_first_frame_in_range():
    tracker = SettleTracker(Settle(pixels=2.0, time=0.0, timeout=30.0), start=0.0)
    assert [p.done for p in _run(tracker, [(1, 3.0), (2, 1.9)])] == [False, True]


@pytest.mark.parametrize(
    ("fields", "words"),
    [
        ({"pixels": 0.0}, "pixels must be finite and positive"),
        ({"time": -1.0}, "time must be finite and zero or more"),
        ({"timeout": math.inf}, "timeout must be finite"),
        ({"pixels": "1.5"}, "pixels must be a number, got '1.5'"),
        ({"time": True}, "time must be a number, got True"),
    ],
)
def test_bad_settle_settings_are_refused_with_what_was_given(fields, words):
    with pytest.raises(InputError, match=words):
        Settle(**fields)


def test_with_no_frame_the_timeout_still_ends_settling():
    tracker = SettleTracker(Settle(pixels=1.0, time=5.0, timeout=30.0), start=0.0)
    assert tracker.expired(29.0) is None
    failed = tracker.expired(31.0)
    assert failed.done and failed.status == 1 and "no frame settled" in failed.error


def test_a_frame_exposed_while_the_mount_moved_neither_breaks_nor_ends_the_time_in_range():
    tracker = SettleTracker(Settle(pixels=1.0, time=3.0, timeout=60.0), start=0.0)
    progress = [
        tracker.frame(1, 0.5),
        tracker.frame(2, 3.0, moving=True),  # smeared by a pulse: not judged
        tracker.frame(3, 0.4, moving=True),
        tracker.frame(4, 0.6),
    ]
    assert [p.time for p in progress] == [0.0, 1.0, 2.0, 3.0]
    assert [p.done for p in progress] == [False, False, False, True]
    assert progress[-1].dropped_frames == 0
