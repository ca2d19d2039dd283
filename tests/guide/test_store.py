"""The SQLite log and its PHD2 export."""

from __future__ import annotations

import re
import sqlite3
import time

import pytest

from donutguide import InputError
from donutguide.guide.phd2 import export_phd2
from donutguide.guide.store import Store


def test_rows_are_committed_at_once_and_survive_reopening(tmp_path):
    path = tmp_path / "guide.sqlite"
    store = Store(path)
    run = store.start_run({"a": 1})
    frame = store.frame(file="f1", t_start=0.0, exposure=20.0, x=0.1, y=-0.2, ok=1, reason="")
    store.correction(
        frame=frame,
        axis="ra",
        mode="pid",
        requested_ms=-50.0,
        sent_ms=50.0,
        applied_ms=50.0,
        direction="E",
        clamped=0,
        note="",
    )
    store.event(0.0, "guiding", "started")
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
    calibration = {"matrix": [[0.005, 0.0], [0.0, 0.005]], "declination": 10.0, "pier_side": "west"}
    store.start_run({"calibration": calibration, "optics": {"plate_scale": 1.5}})
    for k in range(3):
        frame = store.frame(file=f"f{k}", t_start=25.0 * k, x=0.1 * k, y=0.0, ok=1, reason="")
        store.correction(
            frame=frame,
            axis="ra",
            mode="pid",
            requested_ms=-20.0 * k,
            sent_ms=20.0 * k,
            applied_ms=20.0 * k,
            direction="E",
            clamped=0,
            note="",
        )
    written = export_phd2(store, tmp_path / "phd2.txt")
    text = (tmp_path / "phd2.txt").read_text().splitlines()
    assert written == 3
    assert text[0].startswith("PHD2 version")
    assert any(line.startswith("Guiding Begins at") for line in text)
    header = next(i for i, line in enumerate(text) if line.startswith("Frame,Time,mount"))
    rows = [line.split(",") for line in text[header + 1 :] if line[:1].isdigit()]
    assert [row[0] for row in rows] == ["1", "2", "3"]
    assert rows[2][9:11] == ["40", "E"]  # 40 ms East: a negative RA guide distance
    assert float(rows[2][7]) == pytest.approx(-40 * 0.005)


def test_phd2_export_needs_the_plate_scale_when_the_run_has_none(tmp_path):
    store = Store(tmp_path / "guide.sqlite")
    calibration = {"matrix": [[0.005, 0.0], [0.0, 0.005]], "declination": 0.0, "pier_side": "west"}
    store.start_run({"calibration": calibration})
    store.frame(file="f", t_start=1.7e9, x=0.1, y=0.0, ok=1, reason="")
    with pytest.raises(InputError, match="plate scale"):
        export_phd2(store, tmp_path / "phd2.txt")
    assert export_phd2(store, tmp_path / "phd2.txt", plate_scale=1.2) == 1
    assert "Pixel scale = 1.20 arc-sec/px" in (tmp_path / "phd2.txt").read_text()


def test_phd2_export_has_one_section_per_reference_with_its_calibration(tmp_path):
    store = Store(tmp_path / "guide.sqlite")
    base = {"matrix": [[0.005, 0.0], [0.0, 0.005]], "declination": 0.0, "pier_side": "west"}
    store.start_run({"calibration": base, "optics": {"plate_scale": 1.5}})
    t0 = 1.7e9
    for field, dec, t in (("a.fits", 20.0, t0), ("b.fits", -35.0, t0 + 600)):
        moved = {**base, "matrix": [[0.004, 0.0], [0.0, 0.005]], "declination": dec}
        store.pointing(t, moved)
        store.frame(file=field, t_start=t, ok=1, reason="reference", reference=field)
        for k in range(1, 4):
            store.frame(
                file=f"{k}", t_start=t + 30 * k, x=0.1, y=0.0, ok=1, reason="", reference=field
            )
    store.pointing(t0 + 700, {**moved, "matrix": [[0.004, 0.0], [0.0, 0.005]]})  # reconnected
    store.frame(file="4", t_start=t0 + 720, x=0.1, y=0.0, ok=1, reason="", reference="b.fits")
    store.event(t0 + 700, "pull-in", "mount connected: the control starts afresh")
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
    store.start_run({"calibration": base, "optics": {"plate_scale": 1.5}})
    t0 = 1_700_000_000.0  # 2023-11-14 22:13:20 UTC
    store.frame(file="r", t_start=t0, ok=1, reason="reference", reference="r")
    store.frame(file="f", t_start=t0 + 30, exposure=30.0, x=0.1, y=0.0, ok=1, reason="")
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
