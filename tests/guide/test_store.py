"""The SQLite log and its PHD2 export."""

from __future__ import annotations

import dataclasses
import json
import math
import re
import sqlite3
import time

import numpy as np
import pytest

from donutguide import InputError
from donutguide.guide import events as ev
from donutguide.guide.journal import Journal
from donutguide.guide.phd2 import export_phd2
from donutguide.guide.records import CorrectionRecord, EventRecord, FrameRecord, PointingRecord
from donutguide.guide.store import Store
from donutguide.measure.shift import Shift


def test_rows_are_committed_at_once_and_survive_reopening(tmp_path):
    path = tmp_path / "guide.sqlite"
    store = Store(path)
    run = store.start_run({"a": 1})
    frame = FrameRecord(run=run, file="f1", t_start=0.0, exposure=20.0, x=0.1, y=-0.2, ok=1)
    correction = CorrectionRecord(0, "ra", "pid", -50.0, 50.0, 50.0, "E", 0, "")
    row = store.write_frame(frame, [correction])
    store.write_event(EventRecord(run, 0.0, 0.0, "guiding", "started"))
    assert store.rows("corrections")[0]["frame"] == row
    # another connection sees everything without the first being closed: nothing buffered
    other = sqlite3.connect(path)
    assert other.execute("SELECT COUNT(*) FROM frames").fetchone()[0] == 1
    assert other.execute("SELECT COUNT(*) FROM corrections").fetchone()[0] == 1
    assert other.execute("SELECT COUNT(*) FROM events").fetchone()[0] == 1
    store.close()
    again = Store(path)
    assert again.start_run({}) == run + 1
    assert len(again.rows("frames")) == 1


def test_phd2_export_has_the_header_and_one_line_per_frame(tmp_path):
    store = Store(tmp_path / "guide.sqlite")
    calibration = {"matrix": [[0.005, 0.0], [0.0, 0.005]]}
    run = store.start_run({"calibration": calibration, "optics": {"plate_scale": 1.5}})
    for k in range(3):
        frame = FrameRecord(run=run, file=f"f{k}", t_start=25.0 * k, x=0.1 * k, y=0.0, ok=1)
        ra = CorrectionRecord(0, "ra", "pid", -20.0 * k, 20.0 * k, 20.0 * k, "E", 0, "")
        store.write_frame(frame, [ra])
    written = export_phd2(store, tmp_path / "phd2.txt")
    text = (tmp_path / "phd2.txt").read_text().splitlines()
    assert written == 3
    assert text[0].startswith("PHD2 version")
    assert any(line.startswith("Guiding Begins at") for line in text)
    header = next(i for i, line in enumerate(text) if line.startswith("Frame,Time,mount"))
    assert text[header + 3].split(",")[0] == "3"
    assert text[header + 3].split(",")[9] == "40"


_SCHEMA_BEFORE_RECORDS = """
CREATE TABLE runs (id INTEGER PRIMARY KEY, started REAL NOT NULL, settings TEXT NOT NULL);
CREATE TABLE frames (
    id INTEGER PRIMARY KEY, run INTEGER NOT NULL REFERENCES runs(id),
    file TEXT, t_start REAL, exposure REAL, x REAL, y REAL, ok INTEGER NOT NULL,
    reason TEXT, sigma_x REAL, sigma_y REAL, flux_ratio REAL, similarity REAL,
    state TEXT, reference TEXT
);
CREATE TABLE corrections (
    id INTEGER PRIMARY KEY, frame INTEGER NOT NULL REFERENCES frames(id), axis TEXT NOT NULL,
    mode TEXT, requested_ms REAL, sent_ms REAL, applied_ms REAL, direction TEXT,
    clamped INTEGER, note TEXT
);
CREATE TABLE events (
    id INTEGER PRIMARY KEY, run INTEGER NOT NULL REFERENCES runs(id), t REAL, wall REAL,
    state TEXT, message TEXT
);
INSERT INTO runs VALUES (1, 0.0, '{"calibration": {"matrix": [[0.005, 0.0], [0.0, 0.005]]}}');
INSERT INTO frames VALUES (1, 1, 'a.fits', 0.0, 20.0, 0.3, 0.4, 1, '', 0.01, 0.01, 1.0, 0.9,
    'guiding', 'r.fits');
INSERT INTO frames VALUES (2, 1, 'b.fits', 25.0, 20.0, 5.0, 5.0, 0, 'cloud', 0.1, 0.1, 0.1, 0.2,
    'guiding', 'r.fits');
INSERT INTO corrections VALUES (1, 1, 'ra', 'pid', -20.0, 20.0, 20.0, 'E', 0, '');
INSERT INTO events VALUES (1, 1, 0.0, 0.0, 'guiding', 'started');
"""


def test_a_log_written_before_the_records_were_typed_reads_and_appends(tmp_path):
    path = tmp_path / "guide.sqlite"
    old = sqlite3.connect(path)
    old.executescript(_SCHEMA_BEFORE_RECORDS)
    old.close()
    store = Store(path)
    summary = store.summary()
    counts = {k: summary[k] for k in ("run", "frames", "rejected", "unmeasured", "guided")}
    # that log holds no distances along the mount's axes: no frame for PHD2's RMS
    assert counts == {"run": 1, "frames": 2, "rejected": 1, "unmeasured": 0, "guided": 0}
    assert math.isnan(summary["rms_px"])
    assert [row["file"] for row in store.rows("frames", 1)] == ["a.fits", "b.fits"]
    assert export_phd2(store, tmp_path / "phd2.txt", plate_scale=1.0) == 2  # not recorded then
    assert [row["rotation"] for row in store.rows("frames", 1)] == [None, None]  # not measured
    run = store.start_run({})
    assert store.reserve_frame() == 3
    turned = FrameRecord(
        run=run, file="c.fits", t_start=50.0, x=0.0, y=0.0, ok=1, rotation=0.2, scale=1.001
    )
    assert store.write_frame(turned, row=3) == 3
    assert store.summary(run)["frames"] == 1
    assert (store.rows("frames", run)[0]["rotation"], store.rows("frames", run)[0]["scale"]) == (
        0.2,
        1.001,
    )
    store.close()
    assert Store(path).rows("frames")[-1]["file"] == "c.fits"  # opens again as it now is


def test_the_derived_schema_has_the_columns_of_the_old_one(tmp_path):
    old = sqlite3.connect(tmp_path / "old.sqlite")
    old.executescript(_SCHEMA_BEFORE_RECORDS)
    new = Store(tmp_path / "new.sqlite").connection
    for table in ("runs", "frames", "corrections", "events"):
        columns = [
            (name, kind, notnull)
            for _, name, kind, notnull, _, _ in old.execute(f"PRAGMA table_info({table})")
        ]
        derived = [
            (name, kind, notnull)
            for _, name, kind, notnull, _, _ in new.execute(f"PRAGMA table_info({table})")
        ]
        assert derived[: len(columns)] == columns, table  # the old ones first, as they were
        assert all(not notnull for _, _, notnull in derived[len(columns) :]), table


def test_phd2_export_needs_the_plate_scale_when_the_run_has_none(tmp_path):
    store = Store(tmp_path / "guide.sqlite")
    calibration = {"matrix": [[0.005, 0.0], [0.0, 0.005]], "declination": 0.0, "pier_side": "west"}
    run = store.start_run({"calibration": calibration})
    store.write_frame(FrameRecord(run=run, file="f", t_start=1.7e9, x=0.1, y=0.0, ok=1))
    with pytest.raises(InputError, match="plate scale"):
        export_phd2(store, tmp_path / "phd2.txt")
    assert export_phd2(store, tmp_path / "phd2.txt", plate_scale=1.2) == 1
    assert "Pixel scale = 1.20 arc-sec/px" in (tmp_path / "phd2.txt").read_text()


def test_phd2_export_has_one_section_per_reference_with_its_calibration(tmp_path):
    store = Store(tmp_path / "guide.sqlite")
    base = {"matrix": [[0.005, 0.0], [0.0, 0.005]], "declination": 0.0, "pier_side": "west"}
    run = store.start_run({"calibration": base, "optics": {"plate_scale": 1.5}})
    t0 = 1.7e9
    for field, dec, t in (("a.fits", 20.0, t0), ("b.fits", -35.0, t0 + 600)):
        moved = {**base, "matrix": [[0.004, 0.0], [0.0, 0.005]], "declination": dec}
        store.write_pointing(PointingRecord(run, t, json.dumps(moved)))
        reference = FrameRecord(run=run, file=field, t_start=t, ok=1, reason="reference")
        store.write_frame(dataclasses.replace(reference, reference=field))
        for k in range(1, 4):
            frame = FrameRecord(run=run, file=f"{k}", t_start=t + 30 * k, x=0.1, y=0.0, ok=1)
            store.write_frame(dataclasses.replace(frame, reason="", reference=field))
    last = FrameRecord(run=run, file="4", t_start=t0 + 720, x=0.1, y=0.0, ok=1, reference="b.fits")
    store.write_frame(last)
    store.write_event(EventRecord(run, t0 + 700, t0 + 700, "pull-in", "mount connected"))
    export_phd2(store, tmp_path / "phd2.txt")
    text = (tmp_path / "phd2.txt").read_text()
    assert text.count("Guiding Begins at ") == text.count("Guiding Ends at ") == 2
    assert "Dec = 20.0 deg" in text and "Dec = -35.0 deg" in text
    second = text.split("Guiding Begins at ")[2]
    rows = [line for line in second.splitlines() if re.match(r"\d+,", line)]
    assert [row.split(",")[0] for row in rows] == ["1", "2", "3", "4"]
    assert "INFO: mount connected" in second


def test_phd2_export_stamps_local_time_as_phd2_does(tmp_path, monkeypatch):
    store = Store(tmp_path / "guide.sqlite")
    base = {"matrix": [[0.005, 0.0], [0.0, 0.005]], "declination": 0.0, "pier_side": "west"}
    run = store.start_run({"calibration": base, "optics": {"plate_scale": 1.5}})
    t0 = 1_700_000_000.0  # 2023-11-14 22:13:20 UTC
    reference = FrameRecord(run=run, file="r", t_start=t0, ok=1, reason="reference")
    store.write_frame(dataclasses.replace(reference, reference="r"))
    store.write_frame(
        FrameRecord(run=run, file="f", t_start=t0 + 30, exposure=30.0, x=0.1, y=0.0, ok=1)
    )
    monkeypatch.setenv("TZ", "America/Santiago")  # UTC-3 on that day
    time.tzset()
    try:
        export_phd2(store, tmp_path / "phd2.txt")
    finally:
        monkeypatch.undo()
        time.tzset()
    text = (tmp_path / "phd2.txt").read_text()
    assert "Guiding Begins at 2023-11-14 19:13:20" in text
    assert "Guiding Ends at 2023-11-14 19:14:20" in text  # the end of the last exposure


def test_a_refused_frame_is_counted_as_not_trusted_and_an_unreadable_file_apart(tmp_path):
    store = Store(tmp_path / "guide.sqlite")
    store.start_run({})
    journal = Journal(store, lambda: "guiding")
    for k, (x, y) in enumerate([(0.1, 0.0), (-0.1, 0.2), (0.3, -0.2)], start=1):
        journal(ev.FrameMeasured(k, store.reserve_frame(), f"{k}.fits", k, 1.0, "guiding",
                                 Shift(x, y), ra_px=x, dec_px=y))  # fmt: skip
    nothing = Shift(math.nan, math.nan, ok=False, reason="no clear peak")
    journal(ev.FrameRefused(4, store.reserve_frame(), "4.fits", 4.0, "guiding", "no clear peak",
                            nothing))  # fmt: skip
    journal(ev.FrameRefused(5, store.reserve_frame(), "5.fits", 5.0, "guiding", "unreadable"))
    summary = store.summary()
    assert (summary["frames"], summary["rejected"], summary["unmeasured"]) == (4, 1, 1)
    assert summary["guided"] == 3
    ra, dec = [0.1, -0.1, 0.3], [0.0, 0.2, -0.2]
    assert summary["rms_px"] == pytest.approx(math.hypot(np.std(ra), np.std(dec)))
    store.close()
