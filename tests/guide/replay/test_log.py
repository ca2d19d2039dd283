"""Reading PHD2 guide logs: PHD2's own real nights, and the logs donutguide writes."""

from __future__ import annotations

import gzip
import io

import numpy as np
import pytest

from donutguide.errors import InputError
from donutguide.guide.calibration import Calibration
from donutguide.guide.phd2_log import GuideLogWriter, Section, axes_of
from donutguide.guide.replay import read_guide_log
from tests.guide.replay.nights import NIGHTS, night


def test_every_real_night_reads_with_its_header_facts():
    frames = {}
    for name in NIGHTS:
        log = read_guide_log(night(name))
        assert len(log.sections) == 1
        s = log.sections[0]
        frames[name] = s.frames
        assert s.x_rate > 0 and s.y_rate > 0 and s.exposure in (2.0, 3.0)
        assert np.all(np.diff(s.time) > 0)
    assert frames == {NIGHTS[0]: 807, NIGHTS[1]: 952, NIGHTS[2]: 666, NIGHTS[3]: 4286}


def test_a_night_s_header_is_read_as_written():
    s = read_guide_log(night(NIGHTS[3])).sections[0]
    assert (s.plate_scale, s.exposure, s.x_rate, s.y_rate) == (2.66, 2.0, 5.683, 5.480)
    assert s.declination == 22.6
    assert s.ra_algorithm == {
        "name": "Hysteresis",
        "hysteresis": 0.1,
        "aggression": 0.65,
        "min_move": 0.15,
        "fast_switch": False,
    }
    assert s.dec_algorithm["name"] == "Resist Switch"
    assert (s.dec_algorithm["min_move"], s.dec_algorithm["aggression"]) == (0.2, 0.8)
    assert s.dec_algorithm["fast_switch"] and s.max_ms == (2500.0, 2500.0)
    # frame 3: 0.104 px West asked, 18 ms sent; frame 23: 0.222 px South, 41 ms
    assert s.ra_pulse_ms[2] == 18 and s.ra_guide[2] == 0.104
    assert s.dec_pulse_ms[22] == 41 and s.dec_guide[22] == 0.222
    assert s.settling[:5].all() and not s.settling[5:200].any()


def test_a_dither_moves_the_lock_along_the_mount_axes():
    s = read_guide_log(night(NIGHTS[3])).sections[0]
    # "DITHER by 0.000, 0.800": 0.8 px along Dec, none along RA, from frame 2669 on
    at = int(np.flatnonzero(s.dithered)[0])
    assert s.time[at] == pytest.approx(5698.385)
    assert s.lock_dec[at] == pytest.approx(0.8, abs=0.01)
    assert s.dec_raw[at] + s.lock_dec[at] == pytest.approx(0.0, abs=0.01)  # the old lock
    assert abs(s.lock_ra[at]) < 0.01 and not np.any(s.lock_dec[:at])


def _our_log() -> str:
    calibration = Calibration(np.array([[0.004, -0.001], [0.001, 0.005]]), declination=10.0)
    axes = axes_of(calibration)
    stream = io.StringIO()
    writer = GuideLogWriter(stream)
    writer.open(1.0e9)
    writer.begin(Section(1.0e9, axes, plate_scale=1.5, exposure_ms=5000, declination=10.0))
    for k in range(20):
        dx, dy = 0.3 * np.sin(k), 0.2 * np.cos(k)
        sent = {"ra": (40.0 + k, "W"), "dec": (30.0, "N")} if k % 2 else {}
        writer.step(axes.row(k + 1, 6.0 * k, dx, dy, sent))
    writer.drop(21, 126.0, "clouds")
    writer.close(1.0e9 + 200)
    return stream.getvalue()


def test_our_own_log_reads_back_its_pulses_and_distances(tmp_path):
    path = tmp_path / "ours.txt.gz"
    path.write_bytes(gzip.compress(_our_log().encode()))
    s = read_guide_log(path).sections[0]
    assert s.frames == 20 and s.dropped == 1 and s.exposure == 5.0
    assert s.x_rate == pytest.approx(4.123, abs=1e-3)
    assert s.ra_pulse_ms[1] == 41 and s.dec_pulse_ms[1] == -30  # West +, North -
    assert s.ra_pulse_px[1] == pytest.approx(s.ra_guide[1], abs=1e-3)
    assert not np.any(s.ra_pulse_ms[::2])


def test_a_file_with_no_guiding_is_refused_in_one_sentence(tmp_path):
    path = tmp_path / "notes.txt"
    path.write_text("hello\n")
    with pytest.raises(InputError, match="no guiding section"):
        read_guide_log(path)
    with pytest.raises(InputError, match="cannot be read"):
        read_guide_log(tmp_path / "missing.txt")
