"""The monitor's state: the guider's events turned into what the page shows."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from donutguide.guide.events import (
    Alert,
    Dithered,
    MountBack,
    MountLost,
    SettleBegin,
    SettleDone,
    Settling,
    StateChanged,
)
from donutguide.measure.shift import Shift
from donutguide.serve.monitor.state import RECENT_FRAMES, MonitorState, state_label
from tests.serve.night import frame_events, reference_event, refused_event, shifts


@pytest.fixture(scope="module")
def night():
    """80 measured frames of a known motion, with the reference they were measured on."""
    reference, changed = reference_event()
    motions = shifts(80)
    return changed, motions, frame_events(reference, motions)


def _state(events) -> MonitorState:
    state = MonitorState(plate_scale=0.5)
    for event in events:
        state.apply(event)
    return state


def test_the_rms_is_the_spread_of_the_star_motion_since_start_and_over_the_last_50(night):
    changed, motions, events = night
    rms = _state([changed, *events]).status()["rms"]
    measured = np.array([(e.shift.x, e.shift.y) for e in events])
    along = np.array([(e.ra_px, e.dec_px) for e in events])
    for span, rows in (("all", slice(None)), ("recent", slice(-RECENT_FRAMES, None))):
        assert rms[span]["count"] == len(measured[rows])
        assert rms[span]["x"] == pytest.approx(np.std(measured[rows, 0]), rel=1e-9)
        assert rms[span]["ra"] == pytest.approx(np.std(along[rows, 0]), rel=1e-9)
        assert rms[span]["dec"] == pytest.approx(np.std(along[rows, 1]), rel=1e-9)
        total = math.hypot(*np.std(along[rows], axis=0))
        assert rms[span]["total"] == pytest.approx(total, rel=1e-9)
        # a turn of the axes keeps the total, and the measured motion is the rendered one
        assert rms[span]["total_xy"] == pytest.approx(total, rel=1e-9)
        assert rms[span]["total"] == pytest.approx(
            math.hypot(*np.std(motions[rows], axis=0)), abs=0.01
        )


def test_frames_come_in_order_and_since_n_gives_only_the_newer(night):
    _, _, events = night
    state = _state(events)
    records = state.frames_since(0)
    assert [r["i"] for r in records] == list(range(1, len(events) + 1))
    assert [r["i"] for r in state.frames_since(75)] == [76, 77, 78, 79, 80]
    assert state.frames_since(80) == [] and state.frames_since(500) == []
    assert records[9]["x"] == pytest.approx(events[9].shift.x)
    assert records[9]["ra_ms"] == pytest.approx(100.0 * events[9].ra_px)  # signed W +
    assert state.status()["frames"] == 80


def test_refused_frames_are_counted_apart_with_their_reason_and_kept_out_of_the_rms(night):
    changed, _, events = night
    state = _state([changed, *events[:10], refused_event(11, 110.0), *events[10:20]])
    status = state.status()
    assert (status["frames"], status["refused"], status["last"]) == (20, 1, 21)
    refused = state.frames_since(10)[0]
    assert refused["refused"] and not refused["used"]
    assert refused["reason"] == "no clear correlation peak: thick cloud"
    assert status["rms"]["all"]["count"] == 20


def test_settling_and_dithers_mark_the_frames_they_cover(night):
    _, _, events = night
    state = _state(
        [
            events[0],
            Dithered(dx=2.0, dy=-1.0),
            SettleBegin(pixels=1.5, time=10.0, timeout=40.0),
            events[1],
            Settling(distance=1.2, time=10.0, settle_time=10.0, star_locked=True),
            events[2],
            SettleDone(status=0, total_frames=2),
            events[3],
        ]
    )
    records = state.frames_since(0)
    assert [r["dither"] for r in records] == [False, True, False, False]
    assert [r["settling"] for r in records] == [False, True, True, False]
    assert state.status()["rms"]["all"]["count"] == 2  # settling frames left out, as PHD2
    texts = [m["text"] for m in state.status()["messages"]]
    assert texts[0].startswith("dithered to (+2.00, -1.00) px")
    assert texts[-1] == "settled"


def test_the_guider_and_mount_states_follow_the_events(night):
    _, _, events = night
    state = _state([events[0]])
    assert (state.status()["state_label"], state.status()["mount"]) == ("Guiding", "connected")
    state.apply(StateChanged("paused", "guiding", "paused by the observer"))
    assert state.status()["state_label"] == "Paused"
    state.apply(MountLost("connection refused"))
    assert state.status()["mount"] == "lost"
    state.apply(MountBack("answering again", away=12.0))
    assert state.status()["mount"] == "reconnected"
    state.apply(Alert("cloud coming", level="warning"))
    last = state.status()["messages"][-1]
    assert (last["level"], last["text"]) == ("warning", "cloud coming")


@pytest.mark.parametrize(
    ("state", "label"),
    [
        ("guiding", "Guiding"),
        ("lost-lock", "LostLock"),
        ("LostLock", "LostLock"),
        ("pull-in", "PullIn"),
        ("stopped", "Stopped"),
        ("", "Unknown"),
    ],
)
def test_state_labels_read_as_the_page_shows_them(state, label):
    assert state_label(state) == label


def test_the_reference_stars_lock_and_the_latest_preview_are_kept(night):
    changed, _, events = night
    state = _state([changed, *events[:3]])
    reference = state.status()["reference"]
    assert reference["shape"] == [128, 128]
    assert reference["lock"] == [63.5, 63.5]
    assert reference["stars"] == [list(star) for star in changed.stars]
    number, preview = state.preview()
    assert number == 3
    np.testing.assert_array_equal(preview, events[2].preview)


def test_the_status_is_strict_json_even_with_nan_numbers(night):
    _, _, events = night
    nan_shift = Shift(math.nan, 0.1, sigma_x=math.inf)
    state = _state([events[0].__class__(**{**events[0].__dict__, "shift": nan_shift})])
    json.dumps(state.status(), allow_nan=False)
    record = json.loads(json.dumps(state.frames_since(0), allow_nan=False))[0]
    assert record["x"] is None and record["sigma_x"] is None and record["y"] == 0.1


def test_rotation_and_scale_are_shown_when_the_shift_has_them(night):
    _, _, events = night
    turned = Shift(0.1, 0.2, rotation=0.012, scale=1.00004)
    state = _state([events[0].__class__(**{**events[0].__dict__, "shift": turned}), events[1]])
    first, second = state.frames_since(0)
    assert (first["rotation"], first["scale"]) == (0.012, 1.00004)
    assert (second["rotation"], second["scale"]) == (0.0, 1.0)  # the projections measure no turn


def test_a_reader_waiting_for_news_wakes_when_an_event_comes(night):
    _, _, events = night
    state = MonitorState()
    version = state.wait(None, timeout=0.0)
    assert state.wait(version, timeout=0.01) == version  # nothing new
    state.apply(events[0])
    assert state.wait(version, timeout=5.0) == version + 1
