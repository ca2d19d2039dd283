"""A guider behind its camera (frames waiting that ended long ago) says so, measures the
newest frames and skips the stale ones, instead of guiding ever further in the past."""

from __future__ import annotations

import datetime as dt
import time

from tests.faults.observatory import DRY_RUN, frames, guided, observatory, write


def _header(start: float) -> dict:
    stamp = dt.datetime.fromtimestamp(start, tz=dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%S.%f")
    return {"OBJECT": "F", "EXPTIME": 1.0, "DATE-OBS": stamp[:-3]}


def test_frames_that_ended_long_ago_are_skipped_as_stale_said_once_and_the_newest_guided(
    tmp_path,
):
    config = observatory(tmp_path, DRY_RUN + "cadence = 1.0\n")
    watched = tmp_path / "frames"
    reference, frame = frames()
    with guided(config, reference, _header(time.time())) as guiding:
        time.sleep(12.0)  # the frames below started after guiding did, and ended 7-10 s ago
        now = time.time()
        for k in range(4):  # waiting all at once: the guider is behind them
            write(watched / f"b-{k}.fits", frame, _header(now - 11.0 + k))
        deadline = time.monotonic() + 60
        while guiding.output().count("stale:") < 4:
            assert time.monotonic() < deadline, guiding.output()
            time.sleep(0.2)
        for k in range(3):  # a few in time (a cadence of 1 s learned)...
            write(watched / f"c-{k}.fits", frame, _header(time.time()))
            time.sleep(1.0)
        guiding.wait_for(4)
        now = time.time()
        for k in range(2):  # ...between stale ones: still behind
            write(watched / f"d-{k}.fits", frame, _header(now - 11.0 + k))
        while guiding.output().count("stale:") < 6:
            assert time.monotonic() < deadline, guiding.output()
            time.sleep(0.2)
        for k in range(3, 8):
            write(watched / f"c-{k}.fits", frame, _header(time.time()))
            time.sleep(1.0)
        guiding.wait_for(9)
    output = guiding.output()
    names = sorted(f.rsplit("/", 1)[-1] for (f,) in guiding.rows("SELECT file FROM frames"))
    assert names == ["a-reference.fits"] + [f"c-{k}.fits" for k in range(8)]  # no stale one
    assert output.count("behind its camera") == 1, output  # said once, not every frame
    assert output.count("caught up with the camera") == 1, output
    assert "caught up with the camera: 6 stale frame(s) were skipped" in output
    warned = guiding.rows("SELECT message FROM events WHERE message LIKE '%behind its camera%'")
    assert len(warned) == 1  # in the log as well as on the console
    assert "Traceback" not in output
