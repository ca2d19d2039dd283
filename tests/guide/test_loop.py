"""The guide loop on a simulated mount and camera: clouds, pier flips, restarts."""

from __future__ import annotations

import os
import sqlite3
import threading
import time

import numpy as np
from astropy.io import fits

from donutguide.guide import Calibration, Guider, GuiderState, Store
from donutguide.guide.references import ReferenceLibrary
from donutguide.guide.watch import guide_folder
from donutguide.mounts import MountModel, SimulatedMount
from donutguide.mounts.base import Direction
from donutguide.settings import GuideSettings
from donutguide.sources import SimulatedCamera, Sky
from donutguide.sources.facts import describe_key, frame_facts
from donutguide.sources.folder import FolderSource


def _rig(folder, sky=None, model=None, seed=2):
    mount = SimulatedMount(model or MountModel(drift_dec=20.0, drift_ra=10.0, declination=30.0))
    camera = SimulatedCamera(
        mount, angle=20.0, exposure=10.0, readout=2.0, substeps=2, sky=sky or Sky(), seed=seed
    )
    calibration = Calibration.from_optics(
        plate_scale=1.0, angle=20.0, guide_rates=mount.guide_rates(), declination=30.0
    )
    guider = Guider(
        mount,
        calibration,
        Store(folder / "guide.sqlite"),
        ReferenceLibrary(folder / "references"),
        GuideSettings(cadence=12.0),
    )
    return mount, camera, guider


def _run(camera, guider, frames):
    steps = []
    for _ in range(frames):
        frame, truth = camera.expose()
        steps.append((guider.step(frame, truth["start"], camera.exposure), truth))
    return steps


def test_guiding_holds_a_drifting_mount(tmp_path):
    _, camera, guider = _rig(tmp_path)
    steps = _run(camera, guider, 40)
    first = steps[0][1]
    late = np.array([(t["x"] - first["x"], t["y"] - first["y"]) for _, t in steps[20:]])
    assert guider.state is GuiderState.GUIDING
    assert np.sqrt(np.mean(late**2)) < 0.1


def test_no_correction_while_a_cloud_passes(tmp_path):
    _, camera, guider = _rig(tmp_path, sky=Sky(clouds=((120.0, 200.0, 0.002),)))
    steps = _run(camera, guider, 30)
    clouded = [s for s, t in steps if 120.0 <= t["start"] < 200.0]
    assert clouded and all(s.shift is not None and not s.shift.ok for s in clouded)
    assert all(not s.pulses for s in clouded)
    after = [s for s, t in steps if t["start"] >= 212.0]
    assert all(s.shift.ok for s in after)


def test_a_pier_flip_keeps_guiding_correct(tmp_path):
    mount, camera, guider = _rig(tmp_path)
    _run(camera, guider, 15)
    mount.flip()
    steps = _run(camera, guider, 25)
    flip_start = steps[0][1]
    late = np.array([(t["x"] - flip_start["x"], t["y"] - flip_start["y"]) for _, t in steps[12:]])
    assert guider.calibration.pier_side == "east"
    assert np.sqrt(np.mean(late**2)) < 0.15


def test_a_restart_reuses_the_reference_and_appends_to_the_log(tmp_path):
    _, camera, guider = _rig(tmp_path)
    _run(camera, guider, 10)
    guider.store.close()
    rows = sqlite3.connect(tmp_path / "guide.sqlite").execute("SELECT COUNT(*) FROM frames")
    before = rows.fetchone()[0]
    assert before == 10
    mount, camera2, guider2 = _rig(tmp_path)  # a new process on the same run folder
    mount.now = 500.0
    steps = _run(camera2, guider2, 5)
    assert steps[0][0].shift is not None  # measured against the stored reference at once
    assert any("library" in row["message"] for row in guider2.store.rows("events"))
    guider2.store.close()
    connection = sqlite3.connect(tmp_path / "guide.sqlite")
    assert connection.execute("SELECT COUNT(*) FROM frames").fetchone()[0] == before + 5
    assert connection.execute("SELECT COUNT(DISTINCT run) FROM frames").fetchone()[0] == 2
    assert connection.execute("PRAGMA journal_mode").fetchone()[0] == "wal"


def test_a_bad_frame_is_logged_and_skipped(tmp_path):
    _, camera, guider = _rig(tmp_path)
    _run(camera, guider, 3)
    frame, truth = camera.expose()
    broken = type(frame)(data=np.full(frame.data.shape, np.nan), header=frame.header, path="broken")
    step = guider.step(broken, truth["start"], camera.exposure)
    assert "broken skipped" in step.message and "finite" in step.message
    assert not step.pulses
    assert _run(camera, guider, 2)[-1][0].shift.ok
    assert any("broken skipped" in row["message"] for row in guider.store.rows("events"))


def test_paused_guiding_measures_but_sends_nothing(tmp_path):
    _, camera, guider = _rig(tmp_path)
    _run(camera, guider, 6)
    guider.pause()
    paused = _run(camera, guider, 3)
    assert all(s.shift.ok and not s.pulses for s, _ in paused)
    guider.resume()
    assert not guider.paused and guider.state is GuiderState.GUIDING
    assert any(s.pulses for s, _ in _run(camera, guider, 4))


def test_reference_keys_normalise_binning_and_pier_side():
    key = frame_facts({"XBINNING": 2.0, "PIERSIDE": " West "}).reference_key((10, 20))
    assert key["binning"] == "2" and key["pier_side"] == "west"
    assert frame_facts({"XBINNING": "junk", "PIERSIDE": "?"}).reference_key((10, 20)) == {
        "field": "",
        "filter": "",
        "binning": "1",
        "shape": [10, 20],
        "pier_side": "",
    }
    assert describe_key(key) == "field (unnamed), filter (none), bin 2, 20x10, pier west"
    sub = frame_facts({"XORGSUBF": 100, "YORGSUBF": 50}).reference_key((10, 20))
    assert sub["origin"] == [100, 50]
    assert describe_key(sub) == "field (unnamed), filter (none), bin 1, 20x10, at (100, 50)"


def _restarted(folder, frames: int = 6):
    """A guider that ran ``frames`` frames, then a new one on the same run folder whose
    mount was moved 15 px off (so the stored reference asks for a correction)."""
    _, camera, guider = _rig(folder)
    _run(camera, guider, frames)
    guider.store.close()
    mount, camera2, guider2 = _rig(folder)
    mount.now = 500.0
    mount.pulse_guide(Direction.WEST, 2000.0)
    mount.now = 503.0
    return mount, camera2, guider2


def test_a_held_frame_that_switches_to_a_stored_reference_sends_nothing(tmp_path):
    _, camera, guider = _restarted(tmp_path)
    frame, truth = camera.expose()
    step = guider.step(frame, truth["start"], camera.exposure, hold="exposed while moving")
    assert step.shift is not None and step.shift.ok  # measured against the stored reference
    assert abs(step.shift.x) + abs(step.shift.y) > 5.0  # it would have asked for a correction
    assert step.pulses == ()
    row = guider.store.rows("frames", guider.store.run)[-1]
    assert row["exposure"] == camera.exposure
    assert row["reason"] == "not used: exposed while moving"
    assert all(c["frame"] != row["id"] for c in guider.store.rows("corrections"))
    later = _run(camera, guider, 2)
    assert any(s.pulses for s, _ in later)  # the next frames are guided from


def test_the_stale_first_frame_after_a_restart_sends_nothing(tmp_path):
    _, camera, guider = _restarted(tmp_path)
    frame, _ = camera.expose()
    folder = tmp_path / "frames"
    folder.mkdir()
    path = folder / "stale.fits"
    fits.PrimaryHDU(frame.data, fits.Header(frame.header)).writeto(path)
    written = time.time() - 3600.0  # saved an hour before this run started
    os.utime(path, (written, written))
    seen = []
    stop = threading.Event()

    def report(arrival, step):
        seen.append((arrival, step))
        stop.set()

    guide_folder(guider, FolderSource(folder, settle=0.0), stop=stop, report=report)
    ((_, step),) = seen
    assert step.shift is not None and step.shift.ok
    assert step.pulses == ()
    row = guider.store.rows("frames", guider.store.run)[-1]
    assert row["reason"] == "not used: it was exposed before guiding started"
    assert all(c["frame"] != row["id"] for c in guider.store.rows("corrections"))


def test_a_new_field_under_the_same_key_is_acquired_after_three_frames(tmp_path):
    mount, camera, guider = _rig(tmp_path)
    _run(camera, guider, 6)
    other = SimulatedCamera(mount, angle=20.0, exposure=10.0, readout=2.0, substeps=2, seed=9)
    steps = _run(other, guider, 6)
    refused, taken, after = steps[:2], steps[2], steps[3:]
    assert all(s.shift is not None and not s.shift.ok and not s.pulses for s, _ in refused)
    assert taken[0].shift is None and "a new field" in taken[0].message
    assert all(s.shift is not None and s.shift.ok for s, _ in after[1:])
    rows = [dict(row) for row in guider.store.rows("frames")]
    assert rows[8]["reason"] == "reference" and rows[8]["ok"] == 1
    events = [row["message"] for row in guider.store.rows("events")]
    assert any("does not match the reference" in m and "a new field" in m for m in events)


def test_a_frame_stopped_by_an_error_gets_its_row(tmp_path):
    from donutguide.frames import Frame

    _, camera, guider = _rig(tmp_path)
    _run(camera, guider, 3)
    good, truth = camera.expose()
    blank = Frame(np.full(good.data.shape, np.nan), good.header, "blank.fits")
    step = guider.step(blank, truth["start"], camera.exposure)
    assert step.shift is None and "blank.fits skipped" in step.message
    rows = [dict(row) for row in guider.store.rows("frames")]
    assert rows[-1]["file"] == "blank.fits" and rows[-1]["ok"] == 0
    assert rows[-1]["reason"].startswith("skipped: ")
    assert guider.step(good, truth["start"], camera.exposure).shift.ok  # and the night goes on
