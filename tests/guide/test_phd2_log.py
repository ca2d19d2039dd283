"""The PHD2 guide log of a guided night, read with PHD2 Log Viewer's rules."""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from donutguide.guide.calibration import Calibration
from donutguide.guide.store import Store
from donutguide.night import NIGHTS, simulate_night
from tests.guide.phd2_viewer import read_log

PLATE_SCALE = 2.06


@pytest.fixture(scope="module")
def night(tmp_path_factory):
    """A guided hour and a half with a passing thick cloud (stars at 0.05 %: refused); its
    log and its PHD2 export."""
    folder = tmp_path_factory.mktemp("night")
    base = NIGHTS["default"]
    simulated = replace(
        base,
        hours=1.4,
        plate_scale=PLATE_SCALE,
        sky=replace(base.sky, clouds=((2000.0, 2400.0, 0.0005),)),
    )
    simulate_night(simulated, folder, runs=("guided",))
    exported = folder / "phd2.txt"
    log = folder / "guide.sqlite"
    command = [sys.executable, "-m", "donutguide.cli", "log", "export", log, "--phd2", exported]
    command = list(map(str, command))
    result = subprocess.run(command, capture_output=True, text=True, check=False)
    assert result.returncode == 0, result.stderr
    store = Store(folder / "guide.sqlite")
    frames = store.rows("frames")
    run = store.rows("runs")[0]
    store.close()
    return {"text": exported.read_text(), "frames": frames, "run": run, "night": simulated}


def _session(night):
    log = read_log(night["text"])
    assert len(log.sessions) == 1  # one field, one guiding period
    return log, log.sessions[0]


def test_the_viewer_includes_exactly_the_trusted_frames(night):
    _, session = _session(night)
    measured = [f for f in night["frames"] if f["reason"] != "reference"]
    trusted = [f for f in measured if f["ok"]]
    refused = [f for f in measured if not f["ok"]]
    assert len(refused) >= 5  # the cloud
    start = night["frames"][0]["t_start"]  # guiding began with the reference frame
    included = [e for e in session.entries if e.included]
    assert [round(e.dt, 3) for e in included] == [round(f["t_start"] - start, 3) for f in trusted]
    written = np.array([(e.dx, e.dy) for e in included])
    assert np.abs(written - [(f["x"], f["y"]) for f in trusted]).max() <= 6e-4
    dropped = [e for e in session.entries if not e.included]
    assert len(dropped) == len(refused)
    assert all(e.mount == "DROP" and e.err >= 2 and e.mass == 0 and e.info for e in dropped)
    assert all("," not in e.info and len(e.info) <= 80 for e in dropped)
    assert all(e.guiding for e in session.entries)  # "guiding enabled" in the Mount line
    assert [e.frame for e in session.entries] == list(range(1, len(measured) + 1))


def test_the_viewer_rms_is_the_guiders_own(night):
    _, session = _session(night)
    rms_ra, rms_dec = session.rms()
    trusted = np.array(
        [(f["x"], f["y"]) for f in night["frames"] if f["ok"] and f["x"] is not None]
    )
    own = math.sqrt(np.var(trusted[:, 0]) + np.var(trusted[:, 1]))
    assert math.hypot(rms_ra, rms_dec) == pytest.approx(own, rel=0.01)


def test_pulses_agree_with_their_guide_distances_and_the_rates(night):
    _, session = _session(night)
    pulsed_ra = [e for e in session.entries if e.radur]
    pulsed_dec = [e for e in session.entries if e.decdur]
    assert len(pulsed_ra) > 50 and len(pulsed_dec) > 50
    for e in pulsed_ra:  # the viewer makes West negative; PHD2 pulses West for positive RA
        assert (e.radur < 0) == (e.raguide > 0), e
        assert abs(e.raguide) == pytest.approx(abs(e.radur) * session.x_rate / 1000, rel=0.15)
    for e in pulsed_dec:  # South negative; PHD2 pulses South for positive Dec
        assert (e.decdur < 0) == (e.decguide > 0), e
        assert abs(e.decguide) == pytest.approx(abs(e.decdur) * session.y_rate / 1000, rel=0.15)
    # and the pulses keep the star at the lock position (they cancel the error predicted
    # for the next frame, so their sign follows the error to come, not the one measured)
    rms = math.sqrt(np.mean([e.raraw**2 for e in session.entries]))
    assert rms < 0.15, rms


def test_header_has_the_runs_declination_plate_scale_rates_and_duration(night):
    log, session = _session(night)
    assert re.fullmatch(r"\d+\.\d+\.\d+ \[donutguide [^\]]+\]", log.version)
    assert math.degrees(session.declination) == pytest.approx(
        night["night"].mount.declination, abs=0.05
    )
    assert session.pixel_scale == pytest.approx(PLATE_SCALE)
    calibration = Calibration.from_dict(json.loads(night["run"]["settings"])["calibration"])
    assert session.x_rate == pytest.approx(np.hypot(*calibration.matrix[:, 0]) * 1000, rel=1e-3)
    assert session.y_rate == pytest.approx(np.hypot(*calibration.matrix[:, 1]) * 1000, rel=1e-3)
    measured = [f for f in night["frames"] if f["reason"] != "reference"]
    began = night["frames"][0]["t_start"]
    assert session.duration == pytest.approx(measured[-1]["t_start"] - began, abs=1e-3)
    header = "\n".join(session.header)
    for key in ("Equipment Profile = ", "Exposure = 20000 ms", "X guide algorithm = ",
                "Y guide algorithm = ", "Max RA duration = ", ", Max DEC duration = ",
                "Pier side = ", "Lock position = ", ", Focal length = ", "parity = "):  # fmt: skip
        assert key in header, key


def test_rows_follow_phd2s_transform_from_camera_to_mount_axes(night):
    _, session = _session(night)
    # PHD2's Mount::TransformCameraCoordinatesToMountCoordinates with the header's angles
    x_angle, y_angle = math.radians(session.x_angle), math.radians(session.y_angle)
    y_error = x_angle - y_angle + math.pi / 2
    for e in [e for e in session.entries if e.included][:40]:
        hyp, theta = math.hypot(e.dx, e.dy), math.atan2(e.dy, e.dx)
        ra = math.cos(theta - x_angle) * hyp
        dec = math.sin(theta - (x_angle + y_error)) * hyp
        assert (e.raraw, e.decraw) == pytest.approx((ra, dec), abs=0.002 * hyp + 2e-3)


def test_the_log_is_stamped_sectioned_and_closed(night):
    text = night["text"]
    lines = text.splitlines()
    begins = [line for line in lines if line.startswith("Guiding Begins at ")]
    ends = [line for line in lines if line.startswith("Guiding Ends at ")]
    assert len(begins) == len(ends) == 1 and begins[0][18:] != ends[0][16:]
    assert lines[-1].startswith("Log closed at ")
    assert all(len(line) <= 253 for line in lines)
    assert any(line.startswith("INFO: new reference") for line in lines)
