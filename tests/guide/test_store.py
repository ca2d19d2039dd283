"""The SQLite log and its PHD2 export."""

from __future__ import annotations

import sqlite3

from donutguide.guide.phd2 import export_phd2
from donutguide.guide.records import CorrectionRecord, EventRecord, FrameRecord
from donutguide.guide.store import Store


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
    run = store.start_run({"calibration": {"matrix": [[0.005, 0.0], [0.0, 0.005]]}})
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
    assert store.summary() == {"run": 1, "frames": 2, "rejected": 1, "unmeasured": 0, "rms_px": 0.5}
    assert [row["file"] for row in store.rows("frames", 1)] == ["a.fits", "b.fits"]
    assert export_phd2(store, tmp_path / "phd2.txt") == 2
    run = store.start_run({})
    assert store.reserve_frame() == 3
    assert store.write_frame(FrameRecord(run=run, file="c.fits", x=0.0, y=0.0, ok=1), row=3) == 3
    assert store.summary(run)["frames"] == 1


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
        assert derived == columns, table
