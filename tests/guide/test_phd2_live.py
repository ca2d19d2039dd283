"""The PHD2 guide log written live from the guider's event stream, read as the viewer reads it."""

from __future__ import annotations

import math
import re

import pytest

from donutguide import DonutguideWarning, InputError
from donutguide.guide import events as ev
from donutguide.guide.calibration import Calibration
from donutguide.guide.control import ControlSettings
from donutguide.guide.phd2_live import LivePHD2Log
from donutguide.measure.shift import Shift
from tests.guide.phd2_viewer import read_log

CALIBRATION = Calibration.from_optics(
    plate_scale=1.5, angle=20.0, guide_rates=(0.5, 0.5), declination=40.0, pier_side="east"
)
SETTINGS = {
    "control": ControlSettings().__dict__,
    "optics": {"plate_scale": 1.5, "focal_length": 800.0, "mount": "INDI Telescope Simulator"},
}
T0 = 1.7e9


def _measured(number: int, x: float, y: float, wall: float, lock=(0.0, 0.0)) -> ev.FrameMeasured:
    """A trusted frame whose pulses undo the error from the lock exactly."""
    west, north = -CALIBRATION.to_mount((x - lock[0], y - lock[1]))
    corrections = (
        ev.Correction("ra", "pid", west, abs(west), abs(west), "W" if west > 0 else "E"),
        ev.Correction("dec", "pid", north, abs(north), abs(north), "N" if north > 0 else "S"),
    )
    return ev.FrameMeasured(
        number, number, f"f{number}.fits", wall, 10.0, "guiding", Shift(x, y),
        corrections=corrections, t=wall, dx=x - lock[0], dy=y - lock[1],
        star=ev.GuideStar(mass=12345.4 + number, snr=42.123, hfd=3.3),
    )  # fmt: skip


def _night(bus: ev.EventBus) -> None:
    publish = bus.publish
    publish(ev.ReferenceChanged("f0.fits", "this frame", "M13", (100, 100), lock=(49.5, 49.5),
                                calibration=CALIBRATION.as_dict(), t=T0))  # fmt: skip
    motions = [(0.4 * math.cos(k), 0.3 * math.sin(2 * k) - 0.2) for k in range(1, 9)]
    for k, (x, y) in enumerate(motions, start=1):
        publish(_measured(k, x, y, T0 + 12.0 * k))
    publish(ev.FrameRefused(9, 9, "f9.fits", T0, "guiding", "x: no clear peak, significance 1.0",
                            Shift(math.nan, math.nan, ok=False), t=T0 + 108.0))  # fmt: skip
    publish(ev.Dithered(2.0, -1.0, wall=T0 + 110.0))
    publish(ev.SettleBegin(1.5, 10.0, 60.0, wall=T0 + 110.0))
    publish(_measured(10, 2.9, -0.4, T0 + 120.0, lock=(2.0, -1.0)))
    publish(ev.SettleDone(0, wall=T0 + 121.0))
    publish(ev.MountLost("no answer from the mount", wall=T0 + 125.0))
    publish(ev.MountBack("the mount answers", away=4.0, wall=T0 + 129.0))
    publish(_measured(11, 2.1, -0.9, T0 + 132.0, lock=(2.0, -1.0)))
    publish(ev.ReferenceChanged("g0.fits", "this frame", "M92", (100, 100),
                                calibration=CALIBRATION.as_dict(), t=T0 + 600.0))  # fmt: skip
    publish(_measured(1, 0.05, -0.02, T0 + 612.0))


@pytest.fixture()
def live(tmp_path):
    bus = ev.EventBus()
    log = LivePHD2Log(tmp_path, SETTINGS)
    bus.subscribe(log)
    _night(bus)
    log.close()
    return log


def test_the_live_log_is_named_and_sectioned_as_phd2s(live, tmp_path):
    assert re.fullmatch(r"PHD2_GuideLog_\d{4}-\d\d-\d\d_\d{6}\.txt", live.path.name)
    assert live.path.parent == tmp_path
    text = live.path.read_text()
    log = read_log(text)
    assert [len(s.entries) for s in log.sessions] == [11, 1]  # one section per field
    assert text.splitlines()[-1].startswith("Log closed at ")
    first = log.sessions[0]
    assert first.duration == pytest.approx(132.0)
    assert first.pixel_scale == 1.5 and math.degrees(first.declination) == pytest.approx(40.0)
    header = "\n".join(first.header)
    assert "Focal length = 800 mm" in header and "Exposure = 10000 ms" in header
    assert "Lock position = 49.500, 49.500" in header and "Pier side = East" in header
    assert "Mount = INDI Telescope Simulator, connected, guiding enabled, " in header


def test_live_rows_carry_phd2s_signs_drops_and_infos(live):
    session = read_log(live.path.read_text()).sessions[0]
    included = [e for e in session.entries if e.included]
    assert len(included) == 10
    dropped = [e for e in session.entries if not e.included]
    assert len(dropped) == 1 and dropped[0].err == 2
    assert dropped[0].info == "x: no clear peak; significance 1.0"
    # after the dither the error is measured from the new lock position
    assert (included[-2].dx, included[-2].dy) == pytest.approx((0.9, 0.6), abs=1e-3)
    for e in included:  # each pulse undoes its error: same sign, West/South positive
        assert e.radur and e.decdur
        assert (e.radur < 0) == (e.raguide > 0) == (e.raraw > 0)
        assert (e.decdur < 0) == (e.decguide > 0) == (e.decraw > 0)
        assert e.raguide == pytest.approx(e.raraw, abs=2e-3)
        # |guide distance| = duration x rate, to the whole millisecond PHD2 writes
        ra_rate, dec_rate = session.x_rate / 1000, session.y_rate / 1000
        assert abs(abs(e.raguide) - abs(e.radur) * ra_rate) <= 0.5 * ra_rate + 1e-3
        assert abs(abs(e.decguide) - abs(e.decdur) * dec_rate) <= 0.5 * dec_rate + 1e-3
    infos = "\n".join(session.infos)
    for text in ("new reference from this frame for M13", "DITHER by 2.000, -1.000",
                 "Settling started", "Settling complete", "MOUNT LOST: no answer",
                 "MOUNT BACK after 4 s"):  # fmt: skip
        assert text in infos, text


def test_a_failing_disk_is_said_once_and_the_log_goes_on_when_it_can(tmp_path):
    bus = ev.EventBus()
    log = LivePHD2Log(tmp_path, SETTINGS)
    bus.subscribe(log)
    log._stream.close()  # the disk went away: the next record fails
    with pytest.warns(DonutguideWarning, match="PHD2 guide log") as said:
        _night(bus)
    log.close()
    assert len(said) == 1  # once, not every record
    text = log.path.read_text()
    assert "INFO: the log could not be written: 1 record(s) lost" in text
    assert text.rstrip().splitlines()[-1].startswith("Log closed at ")
    assert len(read_log(text).sessions[-1].entries) == 1  # the second field's frame


def test_the_header_and_rows_say_what_the_run_knows_as_phd2_writes_them(live):
    text = live.path.read_text()
    assert "full size = 100 x 100" in text  # the reference's frame
    assert "INFO: INFO:" not in text
    assert "DITHER by 2.000, -1.000, new lock pos = 51.500, 48.500" in text  # where, not by
    rows = [e for e in read_log(text).sessions[0].entries if e.included]
    first = next(line for line in text.splitlines() if line.startswith("1,"))
    assert first.split(",")[15:17] == ["12346", "42.12"]  # the guide star's mass and SNR
    assert len(rows) == 10


def test_a_field_with_no_declination_is_logged_and_guided_on(tmp_path):
    bus = ev.EventBus()
    log = LivePHD2Log(tmp_path, SETTINGS)
    bus.subscribe(log)
    unknown = {**CALIBRATION.as_dict(), "declination": None}
    bus.publish(ev.ReferenceChanged("f0.fits", "this frame", "M13", (100, 100),
                                    calibration=unknown, t=T0))  # fmt: skip
    for k in range(1, 4):
        bus.publish(_measured(k, 0.1 * k, -0.1, T0 + 12.0 * k))
        bus.publish(ev.Alert("the mount does not give its declination", wall=T0 + 13.0 * k))
    log.close()
    text = log.path.read_text()
    assert "Dec = Unknown" in text and "INFO: the mount does not give its declination" in text
    assert len(read_log(text).sessions[0].entries) == 3


def test_the_live_log_needs_the_plate_scale(tmp_path):
    with pytest.raises(InputError, match="plate scale"):
        LivePHD2Log(tmp_path, {"optics": {}})


def test_a_log_that_never_guided_leaves_no_file(tmp_path):
    log = LivePHD2Log(tmp_path, SETTINGS)  # the start fails before any frame
    assert log.path.is_file()
    log.close()
    assert list(tmp_path.iterdir()) == []
