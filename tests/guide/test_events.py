"""The guider's event stream and its requests from other threads, on a simulated night."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from donutguide.guide import events as told
from donutguide.guide.watch import guide_folder
from donutguide.mounts import ReconnectingMount, SimulatedMount
from donutguide.mounts.base import Direction, MountError
from donutguide.sources import Sky
from donutguide.sources.folder import FolderSource
from tests.guide.test_loop import _rig, _run


def _heard(guider) -> list:
    events: list = []
    guider.events.subscribe(events.append)
    return events


def test_a_night_is_told_as_typed_events_that_match_the_log(tmp_path):
    _, camera, guider = _rig(tmp_path)
    events = _heard(guider)
    _run(camera, guider, 8)
    (reference,) = [e for e in events if isinstance(e, told.ReferenceChanged)]
    assert reference.source == "this frame" and reference.shape == camera.shape
    assert reference.lock == ((camera.shape[1] - 1) / 2, (camera.shape[0] - 1) / 2)
    true = np.column_stack([camera.stars.x, camera.stars.y])
    for x, y in reference.stars[:5]:  # the brightest stars found are real stars
        assert np.min(np.hypot(true[:, 0] - x, true[:, 1] - y)) < 3.0
    measured = [e for e in events if isinstance(e, told.FrameMeasured)]
    assert len(measured) == 7 and [e.number for e in measured] == list(range(1, 8))
    rows = {row["id"]: row for row in guider.store.rows("frames")}
    corrections = guider.store.rows("corrections")
    for event in measured:
        row = rows[event.row]
        assert (row["file"], row["x"], row["ok"]) == (event.file, event.shift.x, 1)
        logged = [c for c in corrections if c["frame"] == event.row]
        assert [c["requested_ms"] for c in logged] == [c.requested_ms for c in event.corrections]
        # the motion along the mount's (square) axes is the frame's motion, turned
        assert np.hypot(event.ra_px, event.dec_px) == pytest.approx(
            np.hypot(event.shift.x, event.shift.y), rel=1e-9
        )
        assert event.preview.dtype == np.uint8 and max(event.preview.shape) <= told.PREVIEW_SIZE
        assert event.preview.max() == 255
    states = [(e.previous, e.state) for e in events if isinstance(e, told.StateChanged)]
    assert states == [("waiting", "pull-in"), ("pull-in", "guiding")]


def test_a_full_correction_stands_for_the_motion_it_undoes(tmp_path):
    _, camera, guider = _rig(tmp_path)
    events = _heard(guider)
    _run(camera, guider, 3)  # the pull-in corrects the whole error at once
    first = next(e for e in events if isinstance(e, told.FrameMeasured) and e.corrections)
    ra, dec = first.corrections
    for correction, motion in ((ra, first.ra_px), (dec, first.dec_px)):
        if correction.requested_ms:
            assert np.sign(correction.guide_px) == np.sign(motion)


def test_refused_frames_are_told_and_each_has_a_row(tmp_path):
    _, camera, guider = _rig(tmp_path, sky=Sky(clouds=((30.0, 70.0, 0.002),)))
    events = _heard(guider)
    _run(camera, guider, 6)
    frame, truth = camera.expose()
    broken = type(frame)(data=np.full(frame.data.shape, np.nan), header=frame.header, path="bad")
    guider.step(broken, truth["start"], camera.exposure)
    guider.unreadable(truth["start"] + 1, "torn.fits", "not a FITS file")
    refused = [e for e in events if isinstance(e, told.FrameRefused)]
    assert [e.file for e in refused][-2:] == ["bad", "torn.fits"]
    clouded = [e for e in refused if e.shift is not None]
    assert clouded and all(not e.shift.ok and e.reason == e.shift.reason for e in clouded)
    rows = {row["id"]: row for row in guider.store.rows("frames")}
    assert all(rows[e.row]["ok"] == 0 and rows[e.row]["reason"] == e.reason for e in refused)
    assert refused[-2].message.startswith("bad skipped: ") and "finite" in refused[-2].message
    assert refused[-2].reason.startswith("skipped: ")
    messages = [row["message"] for row in guider.store.rows("events")]
    assert refused[-2].message in messages


class _Dropping(SimulatedMount):
    """A simulated mount whose connection drops while ``down``."""

    down = False

    def pulse_guide(self, direction, duration_ms):
        if self.down:
            raise MountError("connection reset")
        return super().pulse_guide(direction, duration_ms)


class _Flaky:
    """Opens the simulated mount, or fails while it is down."""

    def __init__(self):
        self.mount = _Dropping()

    def __call__(self):
        if self.mount.down:
            raise MountError("connection refused")
        return self.mount


def test_the_mount_lost_and_back_are_told_and_logged(tmp_path):
    opener, clock = _Flaky(), [0.0]
    mount = ReconnectingMount(opener, clock=lambda: clock[0]).connect()
    _, camera, guider = _rig(tmp_path)
    camera.mount = opener.mount
    guider.mount = mount
    mount.listen(guider.watch.heard)
    events = _heard(guider)
    _run(camera, guider, 3)
    opener.mount.down = True
    assert not mount.pulse_guide(Direction.WEST, 100.0).sent
    clock[0] = 2.0
    mount.check()  # still down: no news
    opener.mount.down = False
    clock[0] = 3.0
    mount.check()
    news = [e for e in events if isinstance(e, (told.MountLost, told.MountBack))]
    assert [type(e) for e in news] == [told.MountLost, told.MountBack]
    assert news[1].away == pytest.approx(3.0)
    messages = [row["message"] for row in guider.store.rows("events")]
    assert news[0].message in messages and news[1].message in messages


class _Talking(SimulatedMount):
    """A simulated mount whose driver warns once."""

    said: tuple[str, ...] = ("[WARNING] guide rate changed",)

    def news(self) -> list[str]:
        news, self.said = list(self.said), ()
        return news


def test_the_drivers_words_are_an_alert(tmp_path):
    _, _, guider = _rig(tmp_path)
    guider.mount = _Talking()
    guider.mount.listen(guider.watch.heard)
    events = _heard(guider)
    guider.relay()
    guider.relay()
    alerts = [e for e in events if isinstance(e, told.Alert)]
    assert [(a.source, a.level) for a in alerts] == [("mount", "warning")]
    assert "guide rate changed" in alerts[0].message


def test_requests_run_on_the_loops_thread_at_the_next_frame(tmp_path):
    _, camera, guider = _rig(tmp_path)
    _run(camera, guider, 3)
    asked = {}

    def ask():
        asked["pause"] = guider.request(lambda g: (g.pause(), threading.get_ident())[1])
        asked["bad"] = guider.request(lambda g: 1 / 0)

    other = threading.Thread(target=ask)
    other.start()
    other.join()
    assert not asked["pause"].done()  # nothing runs until the loop gets to it
    ((step, _),) = _run(camera, guider, 1)
    assert asked["pause"].result(timeout=0) == threading.get_ident()
    assert step.paused and not step.pulses
    with pytest.raises(ZeroDivisionError):
        asked["bad"].result(timeout=0)
    with pytest.raises(TypeError, match="callable"):
        guider.request("pause")


def test_requests_run_while_the_folder_loop_waits_for_frames(tmp_path):
    _, _, guider = _rig(tmp_path)
    folder = tmp_path / "frames"
    folder.mkdir()
    stop = threading.Event()
    ran = {}

    def ask():
        future = guider.request(lambda g: (stop.set(), threading.get_ident())[1])
        ran["thread"] = future.result(timeout=30)

    other = threading.Thread(target=ask)
    other.start()
    give_up = threading.Timer(60.0, stop.set)  # a loop that never served ends all the same
    give_up.start()
    try:
        guide_folder(guider, FolderSource(folder, settle=0.0), stop=stop)
    finally:
        give_up.cancel()
    other.join(timeout=30)
    assert ran.get("thread") == threading.get_ident()
