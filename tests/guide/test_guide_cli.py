"""`donutguide guide` and `calibrate` as a user runs them, with the dry-run mount."""

from __future__ import annotations

import socket
import time

import numpy as np
import pytest
from astropy.io import fits

from donutguide.mounts.indi import IndiMount
from tests.guide.phd2_viewer import read_log
from tests.guide.test_real_servers import DEC, RA, Guiding
from tests.helpers import rendered_pair, run_cli
from tests.indi_server import point_west_of_meridian, running_indi

DRY_RUN = """
[mount]
backend = "none"

[camera]
plate_scale = 1.0

[run]
folder = "run"
watch = "frames"
"""


def _setup(tmp_path, text=DRY_RUN):
    config = tmp_path / "observatory.toml"
    config.write_text(text, encoding="utf-8")
    (tmp_path / "frames").mkdir()
    return config


@pytest.fixture(params=["none", pytest.param("indi", marks=pytest.mark.indi)])
def observatory(request, tmp_path):
    """An observatory.toml for a dry run, or for the real INDI telescope simulator."""
    if request.param == "none":
        yield _setup(tmp_path)
        return
    with running_indi() as server:
        mount = IndiMount(server.address).connect()
        point_west_of_meridian(mount, RA, DEC)
        mount.close()
        indi = f'backend = "indi"\naddress = "{server.address}"\ntimeout = 5.0\n'
        yield _setup(tmp_path, DRY_RUN.replace('backend = "none"\n', indi))


def _write(path, image, header, overwrite=False):
    fits.PrimaryHDU(image.astype(np.float32), fits.Header(header)).writeto(
        path, overwrite=overwrite
    )


def test_a_bad_configuration_is_one_clear_message(tmp_path):
    config = tmp_path / "observatory.toml"
    config.write_text('[mount]\nbackend = "indi"\ntimeout = "long"\n[camra]\n')
    result = run_cli("guide", "--config", config, "--watch", tmp_path)
    assert result.returncode == 2
    assert "mount.timeout" in result.stderr and "camra" in result.stderr
    assert "Traceback" not in result.stderr + result.stdout


def test_no_folder_to_watch_and_no_mount_to_calibrate_are_refused(tmp_path):
    config = _setup(tmp_path)
    config.write_text(DRY_RUN.replace('watch = "frames"\n', ""))
    result = run_cli("guide", "--config", config)
    assert result.returncode == 2 and "--watch" in result.stderr
    result = run_cli("calibrate", "--config", config, "--watch", tmp_path)
    assert result.returncode == 2 and "needs a mount" in result.stderr


def test_half_written_and_corrupt_files_and_a_restart(tmp_path, observatory):
    config = observatory
    frames = tmp_path / "frames"
    reference, frame, _ = rendered_pair((1.5, -0.75), shape=(128, 128))
    _write(frames / "a-reference.fits", reference, {"OBJECT": "F"})
    (frames / "b-corrupt.fits").write_bytes(b"SIMPLE  = T" + bytes(range(256)) * 40)
    _write(frames / "a2-old.fits", frame, {"OBJECT": "F"})  # from before guiding started
    (frames / "notes.txt").write_text("not a frame")
    _write(frames / "c-dark.fits", frame, {"IMAGETYP": "Dark Frame"})
    guiding = Guiding(config)
    try:
        guiding.wait_for(1)
        whole = frames / "d-science.fits"
        _write(tmp_path / "whole.fits", frame, {"OBJECT": "F"})
        data = (tmp_path / "whole.fits").read_bytes()
        with open(whole, "wb") as out:  # the camera software is still writing it
            out.write(data[: len(data) // 2])
            out.flush()
            time.sleep(3.0)  # long enough for the watcher to look at it, more than once
            rows = guiding.rows("SELECT file FROM frames")
            assert not any("d-science" in file for (file,) in rows)
            out.write(data[len(data) // 2 :])
        guiding.wait_for(4, timeout=120)  # the science frames, and the corrupt file given up
    finally:
        assert guiding.stop() == 0, guiding.output()
    rows = {
        file.rsplit("/", 1)[-1]: (ok, x, y, reason)
        for file, ok, x, y, reason in guiding.rows("SELECT file, ok, x, y, reason FROM frames")
    }
    ok, x, y, _ = rows["d-science.fits"]
    assert ok == 1 and abs(x - 1.5) < 0.05 and abs(y + 0.75) < 0.05  # the whole frame
    assert rows["b-corrupt.fits"][0] == 0 and rows["b-corrupt.fits"][3]
    assert "notes.txt" not in rows and "c-dark.fits" not in rows
    assert rows["a2-old.fits"][3] == "not used: it was exposed before guiding started"
    events = [m for (m,) in guiding.rows("SELECT message FROM events")]
    assert any("c-dark.fits skipped" in m for m in events)
    if "none" in config.read_text():
        dry = guiding.rows("SELECT note FROM corrections WHERE note LIKE 'dry run%'")
        assert dry, "the dry run logs what it would have sent"
    else:
        assert guiding.rows("SELECT applied_ms FROM corrections WHERE applied_ms > 0")
    # PHD2's guide log was written alongside, as the frames came
    logs = sorted((tmp_path / "run").glob("PHD2_GuideLog_*.txt"))
    assert len(logs) == 1, guiding.output()
    text = logs[0].read_text()
    session = read_log(text).sessions[0]
    assert any(e.included and abs(e.dx - 1.5) < 0.05 for e in session.entries)
    assert any(not e.included and e.err == 6 for e in session.entries)  # the corrupt file
    assert text.splitlines()[-1].startswith("Log closed at ")
    # started again: files already in the log are not measured again
    again = Guiding(config)
    try:
        _write(frames / "e-science.fits", frame, {"OBJECT": "F"})
        again.wait_for(len(rows) + 1)
    finally:
        assert again.stop() == 0
    files = [file for (file,) in again.rows("SELECT file FROM frames")]
    assert len(files) == len(set(files)) == len(rows) + 1


def test_an_unreachable_mount_is_logged_and_the_frames_still_measured(tmp_path):
    with socket.socket() as probe:  # a port where nothing listens
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    indi = f'backend = "indi"\naddress = "127.0.0.1:{port}"\ntimeout = 2.0\n'
    config = _setup(
        tmp_path, DRY_RUN.replace('backend = "none"\n', indi + "guide_rates = [0.5, 0.5]\n")
    )
    reference, frame, _ = rendered_pair((2.0, 1.0), shape=(128, 128))
    guiding = Guiding(config)
    try:
        guiding.wait_ready()
        _write(tmp_path / "frames" / "a.fits", reference, {"OBJECT": "F"})
        time.sleep(1.0)
        _write(tmp_path / "frames" / "b.fits", frame, {"OBJECT": "F"})
        guiding.wait_for(2)
    finally:
        assert guiding.stop() == 0, guiding.output()
    ok, x = guiding.rows("SELECT ok, x FROM frames WHERE file LIKE '%b.fits'")[0]
    assert ok == 1 and abs(x - 2.0) < 0.05
    notes = guiding.rows("SELECT sent_ms, note FROM corrections")
    assert notes and all(sent == 0 and note.startswith("not sent") for sent, note in notes)
    events = " ".join(m for (m,) in guiding.rows("SELECT message FROM events"))
    assert "mount not reachable" in events and "declination is unknown" in events
    said = guiding.output()
    assert "the mount's declination is unknown" in said  # on the console too, not only the log
    line = next(line for line in said.splitlines() if "b.fits: x" in line)
    assert line.count("Connection refused") == 1, line  # the reason both pulses share, once


def test_a_run_folder_that_cannot_be_written_is_one_message(tmp_path):
    config = _setup(tmp_path, DRY_RUN.replace('folder = "run"', 'folder = "observatory.toml/run"'))
    result = run_cli("guide", "--config", config)
    assert result.returncode == 2 and "cannot write the guide log" in result.stderr
    assert "Traceback" not in result.stderr


def _wait_until(condition, guiding, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert guiding.process.poll() is None, guiding.output()
        assert time.monotonic() < deadline, guiding.output()
        time.sleep(0.2)


def test_silence_is_said_and_a_file_written_again_is_measured_again(tmp_path):
    config = _setup(tmp_path, DRY_RUN + "quiet = 2.0\nfile_settle = 0.2\n")
    frames = tmp_path / "frames"
    reference, _, _ = rendered_pair((0.0, 0.0), shape=(128, 128), seed=4)
    guiding = Guiding(config)
    try:
        guiding.wait_ready()
        _wait_until(lambda: "no new FITS file" in guiding.output(), guiding)
        assert "since guiding started" in guiding.output()
        latest = frames / "latest.fits"  # a camera program that overwrites one file
        _write(latest, reference, {"OBJECT": "F"})
        guiding.wait_for(1)
        moved, _, _ = rendered_pair((0.0, 0.0), shape=(128, 128), seed=4)
        for count, (dx, dy) in enumerate(((2, 0), (0, -3)), start=2):
            _write(latest, np.roll(moved, (dy, dx), axis=(0, 1)), {"OBJECT": "F"}, overwrite=True)
            guiding.wait_for(count)
    finally:
        assert guiding.stop() == 0, guiding.output()
    rows = guiding.rows("SELECT file, x, y FROM frames ORDER BY id")
    assert [file.rsplit("/", 1)[-1] for file, _, _ in rows] == ["latest.fits"] * 3
    assert abs(rows[1][1] - 2) < 0.05 and abs(rows[1][2]) < 0.05
    assert abs(rows[2][1]) < 0.05 and abs(rows[2][2] + 3) < 0.05
    events = [m for (m,) in guiding.rows("SELECT message FROM events")]
    assert any(f"no new FITS file in {frames}" in m for m in events)
    assert any("files arrive again after" in m for m in events)


def test_a_dry_run_sizes_ra_pulses_by_the_headers_declination(tmp_path):
    config = _setup(tmp_path)
    reference, frame, _ = rendered_pair((2.0, 0.0), shape=(128, 128), seed=5)
    guiding = Guiding(config)
    try:
        guiding.wait_ready()
        header = {"OBJECT": "F", "OBJCTDEC": "+60 00 00"}  # as MaxIm and NINA write it
        _write(tmp_path / "frames" / "a.fits", reference, header)
        guiding.wait_for(1)
        _write(tmp_path / "frames" / "b.fits", frame, header)
        guiding.wait_for(2)
    finally:
        assert guiding.stop() == 0, guiding.output()
    (x,) = guiding.rows("SELECT x FROM frames WHERE file LIKE '%b.fits'")[0]
    rows = guiding.rows("SELECT requested_ms FROM corrections WHERE axis = 'ra'")
    # 1"/px at guide rate 0.5 (7.52"/s on the equator): 133 ms per px there, twice at Dec 60
    assert rows and abs(rows[0][0] / abs(x) - 2 * 1000 / 7.52) < 10
    events = " ".join(m for (m,) in guiding.rows("SELECT message FROM events"))
    assert "sized for the frame header's Dec +60.0" in events


def test_a_watched_folder_that_goes_away_and_comes_back_is_said(tmp_path):
    config = _setup(tmp_path, DRY_RUN + "file_settle = 0.2\n")
    frames = tmp_path / "frames"
    reference, _, _ = rendered_pair((0.0, 0.0), shape=(96, 96), seed=6)
    guiding = Guiding(config)
    try:
        guiding.wait_ready()
        frames.rmdir()  # an unmounted share, a folder deleted by mistake
        _wait_until(lambda: "is gone" in guiding.output(), guiding)
        frames.mkdir()
        _wait_until(lambda: "is back" in guiding.output(), guiding)
        _write(frames / "a.fits", reference, {"OBJECT": "F"})
        guiding.wait_for(1)  # and files are picked up again
    finally:
        assert guiding.stop() == 0, guiding.output()
    events = [m for (m,) in guiding.rows("SELECT message FROM events")]
    assert any(f"the watched folder {frames} is gone" in m for m in events)
    assert any(f"the watched folder {frames} is back" in m for m in events)
